# The study's times, shared by every script that runs study cases on the device, so that cases
# carried between calls (.carry_study/) were all run to the same end and analysed from the same
# snapshot: 2.4-4.4 ms at 12.75 m/s, scaled by 12.75/V for the slower jets.
STUDY_TIMES="--t-end 4.4e-3 --snapshot-every 2e-4 --from 2.4e-3 --scale-time 12.75"
