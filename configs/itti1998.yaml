# itti1998: the Itti-Koch-Niebur 1998 baseline as D. Walther's SaliencyToolbox computes it by
# default (defaultSaliencyParams + makeSaliencyMap; spec ITTI.md §2). Keys mirror the arguments
# of avsm_torch.itti.Itti1998 / build_itti1998; unknown keys are rejected.
name: itti1998
description: Itti, Koch & Niebur (1998) saliency as the SaliencyToolbox computes it by default (baseline).
dtype: float32

# features, combined in this order, and their weights
features: [color, intensity, orientation]
weights: [1.0, 1.0, 1.0]

# pyramid (factor 2 per level); levels are numbered from 1 (the input image)
pyramid_type: dyadic
min_level: 3          # centre levels c = min_level .. max_level
max_level: 5
min_delta: 3          # surround offsets delta = min_delta .. max_delta (s = c + delta <= 9)
max_delta: 4
map_level: 5          # output resolution: 1/16 of the input per side

# normalisation operator: iterative (Itti & Koch 2000; toolbox default) or localmax
normtype: iterative
num_iter: 3

# Gabor orientation filters
gabor_period: 7.0     # pixels
gabor_sigma: 2.3333   # pixels (exactly 2.3333, not 7/3)
gabor_elongation: 1.0
gabor_size: 9         # 9 x 9 taps
gabor_phases: [0.0, 90.0]
orientations: [0.0, 45.0, 90.0, 135.0]
ori_compute_mode: efficient   # orientation on levels min_level .. min(max_level + max_delta, L)
gabor_border: toolbox         # the toolbox's conv2PreserveEnergy row factors as Octave produced them

# colour opponency: zeroed where max(r, g, b) < color_threshold (absolute)
color_threshold: 0.1

# exclusion mask: none
exclusion_mask: null
