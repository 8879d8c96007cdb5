# Plunge depth -> axial force model of fpj_control (two poles, one zero, dead time,
# gain K(T) = max(K_ref + dK/dT (T - T_ref), K_min)). N/mm, N/(mm K), degC, s.
# Written by fpj_control.identify_force (step tests on the simulated machine).
format: fpj_force_model
version: 1
material: pehd_6082
source: 'fpj_control.identify_force: depth steps +-0.05 mm in the feed on the machine
  core (pehd_6082, n = 375, 600 1/min, seed 1)'
parameters:
  gain_ref_n_per_mm: 4972.866267534843
  gain_slope_n_per_mm_k: -8.667001455250288
  reference_temperature_c: 240.0
  gain_min_n_per_mm: 994.5732535069687
  dead_time_s: 0.11799596731245143
  pole1_tau_s: 0.1442010633514325
  pole2_tau_s: 0.0014420106335229438
  zero_tau_s: 0.03265412199785807
fit:
  fit_percent_375rpm: 90.03338144671254
  fit_percent_600rpm: 93.23613730417546
  held_out_fit_percent_500rpm: 93.28855190666461
