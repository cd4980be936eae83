"""The iDT + Fisher vector + linear SVM baseline of the paper's Table IV (Wang & Schmid 2013).

trajectories.py (dense sampling, tracking, pruning) uses descriptors.py (HOG/HOF/MBH from
integral histograms) and camera.py (homography, compensated flow); fisher.py encodes,
model.py stores a trained classifier as arrays, pipeline.py runs cache -> fit -> evaluate.
"""
