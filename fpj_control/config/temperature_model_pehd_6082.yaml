# Tool-temperature model of fpj_control, Meyer et al. 2021 eq. (7)/(16)-(18).
# c1 degC/W, c2 degC*min/mm, c3 degC*min^2/mm^2, c4 -, tau s, T_inf degC, dead time s
format: fpj_temperature_model
version: 1
material: pehd_6082
source: Meyer et al. 2021, Table 2; dead time section 5
parameters:
  c1_c_per_w: 0.25
  c2_c_min_per_mm: -0.534
  c3_c_min2_per_mm2: 0.0003502
  c4: 10.813
  tau_s: 10.096
  ambient_temperature_c: 22.0
  dead_time_s: 0.128
fit: {}
