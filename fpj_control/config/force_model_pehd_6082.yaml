# Plunge depth -> axial force model of fpj_control (two poles, one zero, dead time,
# gain K(T) = max(K_ref + dK/dT D + c D^2, K_min), D = T - T_ref, held at the
# vertex below it). N/mm, N/(mm K), N/(mm K^2), degC, s.
# Written by fpj-identify-force (step tests on the simulated machine).
format: fpj_force_model
version: 2
material: pehd_6082
source: 'fpj-identify-force: depth steps +-0.05 mm in the feed on the machine core
  (pehd_6082, n = 375, 600 1/min, seed 1)'
parameters:
  gain_ref_n_per_mm: 4998.429366784183
  gain_slope_n_per_mm_k: -7.960002178987299
  reference_temperature_c: 240.0
  gain_min_n_per_mm: 999.6858733568366
  dead_time_s: 0.09354830502800587
  pole1_tau_s: 0.6664539033314905
  pole2_tau_s: 0.12397271204017182
  zero_tau_s: 0.6311342601946723
  gain_curvature_n_per_mm_k2: -0.017524322595685086
fit:
  fit_percent_375rpm: 97.6656153725594
  fit_percent_600rpm: 96.5813775718568
  held_out_fit_percent_500rpm: 96.87366711484853
