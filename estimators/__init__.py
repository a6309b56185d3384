"""Batched Gaussian filters of the SLAM belief (installed as ``activeslam.estimators``).

:mod:`~activeslam.estimators.base` (the estimator protocol), :mod:`~activeslam.estimators.gaussian`
(one filter: a moment approximation x a covariance update, standard or Joseph, eq. 12),
:mod:`~activeslam.estimators.ekf` (linearisation: the EKF of eqs. 11-12) and
:mod:`~activeslam.estimators.ukf` (sigma points: the UKF).
"""
