# Tool-temperature model of fpj_control, Meyer et al. 2021 eq. (7)/(16)-(18).
# c1 degC/W, c2 degC*min/mm, c3 degC*min^2/mm^2, c4 -, tau s, T_inf degC, dead time s,
# slow mode (fpj's extension, 0 = eq. (7)): fraction beta -, time constant tau_s s
format: fpj_temperature_model
version: 2
material: pehd_6082
source: fpj-sysid fit of eq. (7) with the slow mode to 10 bags (summed NRMSE, eq.
  13)
parameters:
  c1_c_per_w: 0.3477689904827197
  c2_c_min_per_mm: -0.38119132510604953
  c3_c_min2_per_mm2: 0.00011674826203746337
  c4: 5.085421851433825
  tau_s: 0.7618984741236025
  ambient_temperature_c: 22.0
  dead_time_s: 0.128
  slow_fraction: 0.8902811222652878
  slow_time_constant_s: 17.227629146229084
fit:
  kappa_fit_PS10_percent: 93.49407355745501
  kappa_fit_PS1_percent: 97.29388543129812
  kappa_fit_PS2_percent: 96.61726875451562
  kappa_fit_PS3_percent: 95.53684869129418
  kappa_fit_PS4_percent: 96.16600479326193
  kappa_fit_PS5_percent: 95.95597481408814
  kappa_fit_PS6_percent: 95.09431098678408
  kappa_fit_PS7_percent: 95.25732925322782
  kappa_fit_PS8_percent: 95.19657654612385
  kappa_fit_PS9_percent: 96.90000215844755
  summed_nrmse: 0.424877250135037
