name: mse
unit: rad   # rad | deg
