# Extended Kalman filter, standard covariance update (I - K H) P.
_target_: estimators.ekf.EKF
structured: true
