# Unscented Kalman filter with the Joseph-form covariance update (eq. 12 of the paper): sigma
# points + Joseph (estimators/gaussian.py); alpha=1, beta=2, kappa=0 keep every weight >= 0.
_target_: activeslam.estimators.ukf.JosephUKF
alpha: 1.0
beta: 2.0
kappa: 0.0
local: true   # sigma points of the states a step / sighting touches (estimators/ukf.py)
