# A block of tool temperature samples T_F from the in-tool thermocouple, as received
# from the temperature measurement system (TMS) over WLAN at 220 Hz.
std_msgs/Header header          # stamp = measurement time of the first sample (sim time)
uint64 first_sequence           # TMS sample index of the first sample (gaps = lost samples)
float64 sample_period_s         # time between samples, s (1/220)
float64[] temperature_c         # T_F, degC; NaN where the TMS reported an invalid sample
