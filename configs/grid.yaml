# The main job: both ISO 10068:2012 models in x, y and z over the standard's
# 10-500 Hz range in preferred 1/3-octave bands, four force amplitudes from
# 50 to 400 N and eight tool masses from 1 to 8 kg, 300 s from rest each:
# 2 x 3 x 18 x 4 x 8 = 3456 cases.
models: [iso10068_2012_model1, iso10068_2012_model2]
directions: [x, y, z]
frequency: {third_octave: [10, 500]}                # Hz
amplitude: [50, 100, 200, 400]                      # N
tool_mass: {start: 1, stop: 8, num: 8}              # kg
duration: 300                                       # s
integrator: rk4
dt: auto
