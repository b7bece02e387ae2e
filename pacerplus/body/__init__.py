"""The body: the skeleton conventions and the MuJoCo humanoid built from them."""
