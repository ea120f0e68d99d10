"""Human 36 body: anthropometry, URDF, Pinocchio dynamics, passive moments, muscle paths.

Pure numerics: nothing here imports rclpy.
"""
