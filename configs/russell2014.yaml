# Russell et al. (2014) proto-object saliency, as the public MATLAB reference computes it.
# Every key of shared spec PARAMETERS.md that applies to the static I/C/O model. Overrides passed to
# avsm_torch.create_model use the same keys, dotted ("pyramid.levels": 8) or nested (pyramid={"levels": 8}).
# Keys marked (fixed) document the reference's choice; only that value is accepted. Where each key
# goes: the tables of avsm_torch/models/config.py.
name: russell2014
description: Proto-object saliency (Russell et al. 2014), channels I, C, O; reference combination 1/3·ΣN(CM).
dtype: float32               # compute precision; float64 reproduces the reference to rounding
channels: [intensity, color, orientation]
orientations_deg: [0, 45, 90, 135]
input:
  rescale: global_minmax     # (fixed) one min-max over all three planes (§1.1)
color:
  lum_mask_frac: 0.1         # colour only where I >= 0.1·max I (§1.3)
pyramid:
  levels: 10
  mode: half                 # half (factor 0.7071) or full (0.5)
  factor_half: 0.7071        # the literal value, not 1/sqrt(2)
  factor_full: 0.5
resize:
  kernel: cubic              # (fixed) Keys a = -0.5 for the pyramid and the merge
  antialias: true
  boundary: mirror           # mirror (current MATLAB) or clamp (older MATLAB)
  variant: matlab            # matlab or octave_native (comparisons only)
cs:
  zero_cross_radius: 2       # r of calcSigma
  surround_ratio: 3          # sigma_o = 3·sigma_i
  halfsize_factor: 3         # half-size ceil(3 sigma): 19×19 kernel
  padding: replicate         # (fixed)
edge:
  lambda: 4
  sigma_factor: 0.56
  gamma: 0.5
gabor:
  nstds: 2
  normalize: unit_area_mean_free   # (fixed) 1/(2π σx σy), then subtract the mean
ori_cs:
  lambda: 8
  sigma_factor: 0.4
  gamma: 0.8
norm:
  M: 10
  thresh_frac: 0.1           # (fixed) local-maximum threshold M/10
  neighbourhood: 4_connected_interior   # (fixed)
bo:
  vm_halfsize_factor: 3      # 13×13 von Mises kernels (kappa = R0, derived)
  vm_padding: zero           # (fixed)
  scale_weight_base: 0.5
  scale_resize: nearest      # (fixed)
  alpha: 1
  w_opp: 1
group:
  w_b: 1
  pad_excitatory: replicate  # (fixed)
  pad_inhibitory: max        # (fixed) constant = max of the inhibitory map
  wta_tie: lowest_index      # (fixed)
merge:
  collapse_level: 8
  resize: cubic              # (fixed)
fusion:
  mode: reference            # (fixed for this model) 1/3·Σ N(CM) over I, C, O
  reference_weight: 0.3333333333333333
threshold:
  high_salience: 0.75        # (fixed) the isocontour level of the overlays
  contour_tol: 0.02          # (fixed)
proposals:                   # ProtoObjectProposer (avsm_torch/proposals/proposer.py), chosen on the tuning seeds of tools/bench_proposals.py
  max_proposals: 100         # boxes per image after NMS
  iou_threshold: 0.45        # NMS overlap (tuning scenes, with ring 0.35, against 0.5 and ring 0.25: R@5 0.602 -> 0.636, R@10 0.784 -> 0.807, R@20 0.864 -> 0.875, AR 0.581 -> 0.594, ABO 0.741 -> 0.747, R@100 0.932 the same; 0.4: R@5 0.682 but R@100 0.920; 0.55: R@5 0.545)
  min_size: 6                # input pixels; narrower or lower boxes are dropped
  levels: 3                  # candidates: components of the finest 3 grouping levels (tuning scenes 10000-10079, cluttered, with the quiet regions: R@20 0.913 -> 0.903, R@100 0.962 and pool 0.976 the same, AR 0.617 -> 0.623, ABO 0.773 -> 0.776 against 4, a fifth less time; textured 10000-10039: R@20 0.982 -> 0.972)
  fine_cells: 85             # a candidate level with a short side above this many cells is max-pooled by floor(short / 85)
  n_thresholds: 4            # cut levels per candidate map, geometric in threshold_range (tuning scenes: R@5 0.534 -> 0.545, R@100 0.920 -> 0.932, ABO 0.701 -> 0.709 against 5)
  threshold_range: [0.04, 0.5]   # of the map's maximum (tuning scenes, 5 levels: R@20 0.807 -> 0.841, R@100 0.886 -> 0.920 against [0.06, 0.5]; [0.03, 0.5] at 4 levels: R@20 0.818)
  channel_maps: true         # also cut each channel's map, not only their sum
  region_cells: 60           # contrast map: the level whose short side is closest to this many cells
  ring: 0.35                 # surround ring width of the contrast score, relative to the box side (tuning scenes, NMS 0.45: R@20 0.864 -> 0.875 against 0.25; 0.3: the same, 0.45: R@20 0.864)
  tight_frac: 0.2            # strip width of the tightness score, relative to the box side
  vote_iou: 0.6              # a box's score sums the evidence of the boxes overlapping it by more than this IoU
  inside_power: 1.0          # evidence = inside^inside_power * contrast^contrast_power * tightness^tight_power
  contrast_power: 0.5         # (tuning scenes, with hollow_power 2: R@20 0.852 -> 0.864, R@10 0.750 -> 0.784, ABO 0.738 -> 0.741 against 1; 0.3: the same R@20, 0.7: R@20 0.852)
  tight_power: 1.0
  max_area: 0.3              # candidates covering more than this fraction of the frame are dropped (unions, the full frame); the scenes' largest object covers 0.15 of a 4:3 frame
  enclosed_grow: 3           # also the regions each cut encloses (complement components off the border), boxes grown by 3 cells (tuning scenes, cluttered, old cuts: candidate pool 0.898 -> 0.955; R@20 0.705 -> 0.784, R@100 0.818 -> 0.886, ABO 0.627 -> 0.680 against 0 = none; 2 cells: 0.727 / 0.864, 4: 0.761 / 0.864)
  enclosed_cuts: 2           # the enclosed regions of the lowest 2 cuts per map (tuning scenes: the same R@20 0.807 and R@100 0.886 as all 5, 20 % less time; 1 cut: R@20 0.784)
  enclosed_channels: true    # of each channel's map too (only the channel sum: R@20 0.807 -> 0.750, R@100 0.886 -> 0.864)
  hollow_power: 2.0          # evidence *= (hollow_floor + (1 - hollow_floor) * hollowness)^hollow_power: an object's core is quiet, a texture patch's is not (tuning scenes, with contrast_power 0.5, against 1 and contrast_power 1: R@5 0.545 -> 0.602, R@10 0.705 -> 0.784, R@20 0.841 -> 0.864, AR 0.518 -> 0.581, ABO 0.709 -> 0.741, R@1 0.261 and R@100 0.932 the same; 1.5: R@5 0.591, 2.5: R@20 0.841)
  hollow_floor: 0.1          # (tuning scenes, with the enclosed regions: R@5 0.489 -> 0.511, R@20 0.784 -> 0.807, ABO 0.680 -> 0.686 against hollow_power 0; floor 0: R@100 0.886 -> 0.841, floor 0.3: R@20 0.784)
  contrast_floor: 0.1         # an enclosed or quiet region's contrast factor = (floor + (1 - floor) * contrast)^contrast_power: its quiet inside is darker than its surround on the region map (tuning scenes 10000-10079, cluttered: R@20 0.875 -> 0.913, R@100 0.955 -> 0.962, candidate pool 0.955 -> 0.976 against 0; the floor on every box: R@20 0.903; 240x320 textured 10000-10039: R@20 0.954 -> 0.982; but 120x160 textured 10024-10071: R@20 0.860 -> 0.787)
  hollow_size: 16             # the hollowness exponent ramps up with the box's shorter side, full from 16 input pixels: a small object's outline fills its box (tuning scenes 10000-10079, cluttered: R@20 0.875 -> 0.913, R@5 0.705 -> 0.726, R@10 0.812 -> 0.840, R@100 0.965 -> 0.962 against 0)
  quiet_cuts: [0.3, 0.6]      # also the quiet regions: channel sum, box-filtered, below these fractions of its mean, components off the border, grown by enclosed_grow (tuning scenes 10000-10079, cluttered: candidate pool 0.951 -> 0.976, R@20 0.885 -> 0.913, R@100 0.938 -> 0.962, ABO 0.751 -> 0.773 against []; [0.5] or [0.4]: pool 0.969)
  quiet_smooth: 3             # box filter of the quiet regions, cells
  quiet_sides: 1             # a quiet region may touch one side of the frame: an object the border cuts (tuning scenes 10000-10079, cluttered: pool 0.976 -> 0.979, R@10 0.840 -> 0.851, R@20 0.903 -> 0.906, R@100 0.962 -> 0.965, ABO 0.776 -> 0.780 against 0; textured, plain, panorama, 480x640, 120x160 the same or better)
  nms_prefix: 400            # NMS over each image's best 400 candidates first (all of them only where that keeps fewer than max_proposals): the same boxes, less time
