"""The Hydra config groups, installed as the data package ``activeslam.conf``."""
