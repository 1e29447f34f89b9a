"""robotsense: the helper library of the open course book on mobile-robot perception.

One module per topic (the book's page "Notation and conventions" states the formulas):

- :mod:`robotsense.sensors`: time of flight, sensor characteristics, quadrature
  encoders, the sensor classification and simulated infrared and sonar sensors.
- :mod:`robotsense.calibration`: curve fitting, inversion and range models.
- :mod:`robotsense.distributions`: error densities and samplers.
- :mod:`robotsense.gaussian`: moments, moment matching, covariance ellipses,
  transforming and fusing Gaussians.
- :mod:`robotsense.mle`: likelihoods, closed-form and numeric maximum likelihood.
- :mod:`robotsense.odometry`: wheel odometry, the ICC arc and other drives.
- :mod:`robotsense.motion`: the odometry and velocity motion models.
- :mod:`robotsense.datasets`: the MIT Killian Court log shipped with the package.
- :mod:`robotsense.grid`: occupancy grids, exact ray casting, distance fields.
- :mod:`robotsense.sensor_models`: the beam model and its EM, the likelihood field,
  scan matching, landmarks.
- :mod:`robotsense.posegraph`: relative poses, pose-graph edge errors and the
  maximum-likelihood fit of the odometry noise parameters.
- :mod:`robotsense.localization`: particle weights, resampling, Monte Carlo and
  EKF localisation.
- :mod:`robotsense.plotting`: the figures of the book.
- :mod:`robotsense.grading`: the checkers the assignments' test cells call.
"""

__version__ = "0.1.0"
