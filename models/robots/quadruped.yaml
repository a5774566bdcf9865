# The shipped quadruped (models/quadruped_v1.sdf, docs/model.md#the-quadruped) under FERL: the
# trot feedforward, diagonal pairs lifting alternately with the paper's cosine law (Eq. 1).
# Legs in quadruped_gait's order: left fore, right fore, left hind, right hind.
name: quadruped
model: quadruped_v1
base_body: torso
joints: [lf_hip_roll, lf_hip_pitch, lf_knee, rf_hip_roll, rf_hip_pitch, rf_knee,
         lh_hip_roll, lh_hip_pitch, lh_knee, rh_hip_roll, rh_hip_pitch, rh_knee]
feet: [lf_foot, rf_foot, lh_foot, rh_foot]
stance: [0.0, 0.7, 1.4, 0.0, 0.7, 1.4, 0.0, 0.7, 1.4, 0.0, 0.7, 1.4]
states:
  - name: diagonal_lf_rh_lift
    duration: period
    targets:
      - {joint: lf_hip_pitch, law: cosine_lift, start: 0.7, end: 1.0}
      - {joint: lf_knee, law: cosine_lift, start: 1.4, end: 2.0}
      - {joint: rh_hip_pitch, law: cosine_lift, start: 0.7, end: 1.0}
      - {joint: rh_knee, law: cosine_lift, start: 1.4, end: 2.0}
  - {name: all_stance_1, duration: period_fraction, fraction: 0.0}
  - name: diagonal_rf_lh_lift
    duration: period
    targets:
      - {joint: rf_hip_pitch, law: cosine_lift, start: 0.7, end: 1.0}
      - {joint: rf_knee, law: cosine_lift, start: 1.4, end: 2.0}
      - {joint: lh_hip_pitch, law: cosine_lift, start: 0.7, end: 1.0}
      - {joint: lh_knee, law: cosine_lift, start: 1.4, end: 2.0}
  - {name: all_stance_2, duration: period_fraction, fraction: 0.0}
kp: 200.0
kd: 5.0
fixed_t_step: 0.25
t_step_range: [0.12, 0.4]
feedback_scale: [0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3]
rl_scale: [0.5, 1.0, 1.0, 0.5, 1.0, 1.0, 0.5, 1.0, 1.0, 0.5, 1.0, 1.0]
fall_drop: 0.2
