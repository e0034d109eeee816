format: jb-book
root: intro
chapters:
  - file: kinematics
  - file: error_system
  - file: proof
  - file: errata
  - file: estimation
  - file: prediction
  - file: turning
  - file: results
  - file: comparison
  - file: verification
  - file: usage
  - file: deploying
  - file: api
