# 1/n sum (1 + alpha |y|^gamma) smoothL1(|y - y'|; beta)  (this paper), paper settings.
# Released code: loss.unit=deg loss.alpha=0.005555555555555556 (1/180), quadratic zone 1 degree.
name: steeringloss2
alpha: 1.0
gamma: 1.0
beta: 1.0   # smooth L1 quadratic zone |x| <= beta, in loss.unit
unit: rad   # rad | deg
