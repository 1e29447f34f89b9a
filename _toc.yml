# Table of contents: chapters in the order of DESIGN.md, then the student
# versions of the assignments (pages that are shown, never executed).
format: jb-book
root: intro
parts:
  - caption: Chapters
    numbered: true
    chapters:
      - file: chapters/01_sensors
      - file: chapters/02_calibration
      - file: chapters/03_uncertainty
      - file: chapters/04_odometry
      - file: chapters/05_motion_models
      - file: chapters/06_sensor_models
      - file: chapters/07_mle
      - file: chapters/08_killian
      - file: chapters/09_localization
  - caption: Assignments
    chapters:
      - file: exercises/01_sensors/01_sensors
      - file: exercises/02_calibration/02_calibration
      - file: exercises/03_gaussians/03_gaussians
      - file: exercises/04_odometry/04_odometry
      - file: exercises/05_motion_models/05_motion_models
      - file: exercises/06_sensor_models/06_sensor_models
      - file: exercises/07_mle/07_mle
      - file: exercises/08_killian/08_killian
      - file: exercises/09_localization/09_localization
  - caption: Reference
    chapters:
      - file: ALGORITHMS
        title: Notation and conventions
