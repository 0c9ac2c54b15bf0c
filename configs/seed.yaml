# The article's study: both ISO 10068:2012 models, the three directions,
# f = 30 Hz, F0 = 200 N, a 5 kg tool, 300 s from rest.
models: [iso10068_2012_model1, iso10068_2012_model2]
directions: [x, y, z]
frequency: 30        # Hz
amplitude: 200       # N
tool_mass: 5         # kg
duration: 300        # s
integrator: rk4
dt: auto
