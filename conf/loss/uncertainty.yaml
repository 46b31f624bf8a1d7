# The paper's terms weighted by learned log-variances (Kendall & Cipolla 2017) instead of k:
# L_trans exp(-s_t) + s_t + L_rot exp(-s_r) + s_r; s_t, s_r are trained with the network.
name: uncertainty
# Initial log-variance s_t of the translation terms.
init_log_var_trans: 0.0
# Initial log-variance s_r of the rotation terms (-3: rotation starts ~20x heavier).
init_log_var_rot: -3.0
# Measure rotation errors as geodesic angles instead of rotation-vector differences.
geodesic: false
# Without a refiner, whether the global terms also enter L_trans and L_rot on the integrated
# poses (see conf/loss/paper.yaml: false, the paper's reading, uses the local terms alone).
integrated_global: false
