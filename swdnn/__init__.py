"""The sliding-window DNN of Taylor et al. (2016) as a library: arrays in, arrays out."""
