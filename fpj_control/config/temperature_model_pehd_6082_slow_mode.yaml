# Tool-temperature model of fpj_control, Meyer et al. 2021 eq. (7)/(16)-(18).
# c1 degC/W, c2 degC*min/mm, c3 degC*min^2/mm^2, c4 -, tau s, T_inf degC, dead time s,
# slow mode (fpj's extension, 0 = eq. (7)): fraction beta -, time constant tau_s s
format: fpj_temperature_model
version: 2
material: pehd_6082
source: fpj-sysid fit of eq. (7) with the slow mode to 10 bags (summed NRMSE, eq.
  13)
parameters:
  c1_c_per_w: 0.37166229370965903
  c2_c_min_per_mm: -0.36884044350607725
  c3_c_min2_per_mm2: 9.988925889619155e-05
  c4: 4.42209325618784
  tau_s: 0.45710574657347003
  ambient_temperature_c: 22.0
  dead_time_s: 0.128
  slow_fraction: 0.905905541802828
  slow_time_constant_s: 17.532801379095705
fit:
  kappa_fit_PS10_percent: 92.88741852808585
  kappa_fit_PS1_percent: 94.79664097412555
  kappa_fit_PS2_percent: 94.36500440313668
  kappa_fit_PS3_percent: 93.75545333219432
  kappa_fit_PS4_percent: 95.91169162077442
  kappa_fit_PS5_percent: 96.08025213595937
  kappa_fit_PS6_percent: 92.73767420794793
  kappa_fit_PS7_percent: 95.0758437009442
  kappa_fit_PS8_percent: 88.5879306728414
  kappa_fit_PS9_percent: 96.09451404092863
  summed_nrmse: 0.5970757638306164
