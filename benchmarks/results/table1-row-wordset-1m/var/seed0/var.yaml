margin: 0.5
alpha_triplet: 1.0
alpha_bce: 1.0
equal_label_budget: true
