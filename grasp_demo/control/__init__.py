"""Moving the arm in physics: the mink IK controller, and MuJoCo's viewer beside it."""
