"""The paper's model (section V) and the scenarios it describes.

:mod:`~activeslam.model.equations` (motion, eqs. 13-22; sightings, eqs. 20, 23-26; written once
over an ops namespace), :mod:`~activeslam.model.system` (the batched multi-robot SLAM model),
:mod:`~activeslam.model.controls` (the plan ``theta`` -> rotational speeds, eq. 29),
:mod:`~activeslam.model.scenario` (a validated scenario and its start distribution) and
:mod:`~activeslam.model.chart` (the end-point coordinates the samplers draw in).
"""
