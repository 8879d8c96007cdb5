# fpj uncertainty model without parameters: the calibrated simulated machine as it is.
# `fpj-campaign --monte-carlo N --uncertainty seeds_only` welds every row N times on that
# one plant; the draws differ only in their seed (the seam's disturbance realisation, the sensor
# noise), so the study shows how much a row's numbers depend on the seed (docs/robustness.md).
description: >-
  The calibrated plant, no parameter drawn: the spread of each row over the seeds alone.
parameters: []
