# @package _global_
# A quick check at reduced scale: python -m activeslam profile=reduced experiment=...
# Valid because the physics is dt-invariant (noise per second, sensor at a fixed rate; see
# activeslam/model/system.py): the same plan in seconds gives the same trace, sightings per
# second and path as at the paper's dt = 0.05, to the O(dt) discretisation error
# (tests/test_physics.py).
scenario:
  dt: 0.25          # 5x coarser steps (5x cheaper rollouts); the largest dt the 4 Hz sensor allows
evaluation:
  runs: 20          # Monte Carlo runs of the best plan: a 95% interval on a mean about 1.6x wider
                    # than the paper profile's 50 runs (sqrt(50/20)), enough for a quick check
