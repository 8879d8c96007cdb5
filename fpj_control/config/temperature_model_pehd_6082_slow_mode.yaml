# Tool-temperature model of fpj_control, Meyer et al. 2021 eq. (7)/(16)-(18).
# c1 degC/W, c2 degC*min/mm, c3 degC*min^2/mm^2, c4 -, tau s, T_inf degC, dead time s,
# slow mode (fpj's extension, 0 = eq. (7)): fraction beta -, time constant tau_s s
format: fpj_temperature_model
version: 2
material: pehd_6082
source: fpj-sysid fit of eq. (7) with the slow mode to 10 bags (summed NRMSE, eq.
  13)
parameters:
  c1_c_per_w: 0.35701683013139884
  c2_c_min_per_mm: -0.42647542329540516
  c3_c_min2_per_mm2: 0.00016535765720519959
  c4: 5.450651840086701
  tau_s: 0.42739030155621166
  ambient_temperature_c: 22.0
  dead_time_s: 0.128
  slow_fraction: 0.9074040944386603
  slow_time_constant_s: 16.648038733434745
fit:
  kappa_fit_PS10_percent: 91.96028711964789
  kappa_fit_PS1_percent: 95.60754436438444
  kappa_fit_PS2_percent: 95.97753228783033
  kappa_fit_PS3_percent: 95.16194874771445
  kappa_fit_PS4_percent: 95.84857529117417
  kappa_fit_PS5_percent: 94.92343537358232
  kappa_fit_PS6_percent: 94.05848552443487
  kappa_fit_PS7_percent: 93.46078383480587
  kappa_fit_PS8_percent: 93.82983991425468
  kappa_fit_PS9_percent: 95.87021608155088
  summed_nrmse: 0.5330135146062013
