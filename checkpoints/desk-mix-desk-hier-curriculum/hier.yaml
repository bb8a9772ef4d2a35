groups: null
n_policies: 2
features_dim: null
hidden: null
param_tolerance: 0.03
