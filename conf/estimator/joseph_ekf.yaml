# Extended Kalman filter, Joseph-form covariance update (eq. 12 of the paper).
_target_: estimators.ekf.JosephEKF
structured: true
