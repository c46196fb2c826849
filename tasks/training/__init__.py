"""The offline training jobs of the shipped networks: the contour detector, the keypoint model and
the segmentation net (their networks stay beside the stages that run them, in tasks/image/)."""
