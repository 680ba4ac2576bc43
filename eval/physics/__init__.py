"""Measurements of the envs' physics through ``gym.make``: the physics check of ``docs/physics.md``
(:mod:`.check`), step responses and their second-order fit (:mod:`.response`, :mod:`.step_response_demo`), and the
exploration-noise probe of fragile tasks (:mod:`.noise_probe`). It imports nothing else of :mod:`impedance_gym.eval`."""
