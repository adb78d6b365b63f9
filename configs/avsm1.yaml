# AVSM1 (seed paper): early fusion, 1/5·[R(I)+R(C)+R(O)+R(M)+R(A)]. All keys of russell2014.yaml
# apply (inherited through `base`), plus the motion, audio and seed-fusion keys below.
base: russell2014
name: avsm1
description: Audio-visual saliency AVSM1 = 1/5 Σ R(CM) over I, C, O, M, A (seed paper, early fusion).
channels: [intensity, color, orientation, motion, audio]
output: avsm1
frame_size: null               # [H, W]: prebuild the audio warp for this frame size (TorchScript needs it)
fusion:
  mode: seed
  vsm_weights: {intensity: 0.25, color: 0.25, orientation: 0.25, motion: 0.25}
  avsm1_weights: {intensity: 0.2, color: 0.2, orientation: 0.2, motion: 0.2, audio: 0.2}
  avsm2_weights: {vsm: 0.5, audio: 0.5}
  avsm3_rescale: true          # R(AVSM3), so 0.75 means the same on every map
  final_rescale: false         # apply R to VSM, AVSM1, AVSM2
  conspicuity_norm_before_rescale: false
  absent_channel: renormalize  # absent/silent audio: drop its weight (AVSM1 = VSM); or zero (literal)
motion:
  estimator: torch             # torch (scriptable) | opencv-dis | opencv-farneback | raft
  last_frame: reuse            # streaming: last frame reuses flow t-1 -> t (or zero)
audio:
  fs: 44100
  frame_len: 4410              # (fixed) 0.1 s = one video frame at 10 frames/s (frames of any length are taken)
  band_hz: [300, 6500]
  grid: [64, 128]              # colatitude rows (cell centres) x azimuth columns
  azimuth_origin: 0.0          # phi_0 of column 0 (pi/128 for pixel centres)
  beam: pwd                    # pwd | maxre | cardioid
  max_order: 7                 # SH order of a call = sqrt(channels) - 1 <= max_order
  array: visisonics64          # array for microphone input: preset name, or null
  array_order: null            # encoder order (null: the largest the array supports)
  radial_filter: softlimit     # softlimit | tikhonov
  max_gain_db: 20.0
  projection: equirectangular  # equirectangular | mercator
  yaw: 0.0                     # azimuth at the image centre (radians)
  azimuth_direction: left      # left: azimuth grows to the left (panorama seen from inside)
  mercator_lat_top: null
