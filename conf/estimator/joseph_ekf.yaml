# Extended Kalman filter, Joseph-form covariance update (eq. 12 of the paper).
_target_: activeslam.estimators.ekf.JosephEKF
structured: true
