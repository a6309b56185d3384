# Extended Kalman filter, standard covariance update (I - K H) P.
_target_: activeslam.estimators.ekf.EKF
structured: true
