"""Tests of mrcr_ompl.coupled."""
