# k_xi of Eq. (13), fitted by `./kuavo calibrate` (kuavo_description/calibration.py). Do not edit.
k_xi:
- 4.220994
- 3.727987
- 0.265281
r_squared:
  x: 0.780495
  y: 0.727987
z_coefficient_of_variation: 0.131266
affine:
  slope:
  - 2.958719
  - 2.54622
  intercept:
  - 0.338605
  - 0.317008
  r_squared:
    x: 0.966513
    y: 0.942721
n_samples: 20
leg_length_range_m:
- 0.4
- 0.6
seed: 0
paper_k_xi:
- 0.51
- 0.62
- 0.07
model_sha256: 789a12817cb907a008bd510bc8713fcb66f1b85aea211720b4b0ea5149920b23
