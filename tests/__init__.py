"""The test suite; its folders mirror the packages of mrcr_ompl."""
