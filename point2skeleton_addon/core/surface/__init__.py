"""The surface the skeleton is read from: reading files, preparing, denoising and orienting points."""
