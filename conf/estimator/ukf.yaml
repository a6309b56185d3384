# Unscented Kalman filter; alpha=1, beta=2, kappa=0 keep every covariance weight >= 0.
_target_: activeslam.estimators.ukf.UKF
alpha: 1.0
beta: 2.0
kappa: 0.0
local: true   # sigma points of the states a step / sighting touches (estimators/ukf.py)
