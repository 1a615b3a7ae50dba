"""Tests of mrcr_ompl.bench."""
