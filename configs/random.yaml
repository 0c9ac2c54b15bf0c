# Random vibration: both ISO 10068:2012 models in x, y and z driven by a
# stationary Gaussian force, flat over 25-200 Hz, 141.4 N rms (amplitude
# 200 N, rms 1/sqrt(2) of it, as the seed study's sine), with a 5 kg tool:
# 16 records of 32 s each after 10 s of start-up that is not counted.
# 2 x 3 x 16 = 96 cases. `integrator: spectral` gives their expected values.
models: [iso10068_2012_model1, iso10068_2012_model2]
directions: [x, y, z]
frequency: 30                 # Hz; a random force does not depend on it
amplitude: 200                # N
tool_mass: 5                  # kg
duration: 32                  # s, counted
settle: 10                    # s, run first and not counted
integrator: rk4
forcing:
  noise:
    random: {band: [25, 200], realisations: 16, seed: 1}
