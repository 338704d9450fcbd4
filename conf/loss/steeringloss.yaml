# 1/(2n) sum (1 + alpha |y|^gamma)^delta (y - y')^2  (Yuan et al.), paper settings.
name: steeringloss
alpha: 1.0
gamma: 1.0
delta: 1.0
unit: rad   # |y| is read in this unit: rad | deg
