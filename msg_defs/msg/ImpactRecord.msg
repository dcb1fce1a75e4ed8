# Raw impact-hammer time record at one response position of a hammer test: the hammer's force
# and one response channel, sampled together (one or several impacts in the record). The node
# collects the records of a test (same site_id, track_id, test_id, direction) until n_positions
# distinct response positions have arrived, computes each position's H1 FRF and coherence with
# the same code as `track-dyn import` (impacts detected, force and response windows, double hits
# and overloads rejected), and processes the resulting MeasurementSet as if it had arrived on
# measurement_set. Further records at a position already received are averaged with it.

string RESPONSE_ACCELERATION="acceleration"   # response in m s^-2 -> accelerance
string RESPONSE_VELOCITY="velocity"           # response in m s^-1 -> mobility
string RESPONSE_DISPLACEMENT="displacement"   # response in m      -> receptance

std_msgs/Header header     # stamp: time of the record; frame_id: the site's track frame

string site_id
string track_id
string test_id             # one hammer test (one excitation point and direction)
string direction           # FrequencyResponse.DIRECTION_VERTICAL or DIRECTION_LATERAL
float64 sleeper_spacing_m
float64 excitation_offset_m      # excitation minus nearest sleeper position, m
float64 excitation_position_m    # along the track, m (site frame)
float64 response_position_m      # along the track, m; equal to the excitation: the point FRF
string rail_point                # e.g. "head_top_centre" (vertical), "head_side" (lateral)
uint32 n_positions               # response positions of the test, the point included

float64 sample_rate_hz
float64[] force_n                # force, N
string response_quantity         # RESPONSE_ACCELERATION, RESPONSE_VELOCITY or RESPONSE_DISPLACEMENT
float64[] response               # response samples in SI (same length as force_n)
float64 force_full_scale_n       # declared full scale of the force channel, N (0 or NaN: unknown)
float64 response_full_scale      # of the response channel, SI (0 or NaN: unknown)
