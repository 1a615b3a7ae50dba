"""Tests of mrcr_ompl.motion."""
