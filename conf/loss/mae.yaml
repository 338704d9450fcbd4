name: mae
unit: rad   # unit pred/target are converted to before the formula: rad | deg
