# anomap train cracks /work/shared/data/cracks/crackforest --out /tmp/m5/model: a crack U-Net (anomap 0.1.0); see cracks-unet.train.json
model: cracks-unet.onnx
output: semantic
class_names:
- crack
input_size:
- 480
- 320
input_name: null
output_names: null
channels: 3
layout: NCHW
color_order: RGB
resize: stretch
pad_value: 0.0
scale: 0.00392156862745098
mean:
- 0.5
std:
- 0.25
score_threshold: 0.87
semantic_activation: sigmoid
mask_threshold: 0.5
nms_iou_threshold: 0.7
max_detections: 300
box_format: xyxy
boxes_normalized: false
threads: 1
