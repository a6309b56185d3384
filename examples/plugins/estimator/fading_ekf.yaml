# A user's plug-in: the fading-memory EKF (examples/plugins/fading_ekf.py).
# Use it with: python -m activeslam --config-dir examples/plugins estimator=fading_ekf
_target_: fading_ekf.FadingEKF
alpha: 1.0         # fading factor on the predicted covariance (1: the plain EKF; try 1.02)
