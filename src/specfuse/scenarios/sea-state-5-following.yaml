# sea-state-5 with the vessel running before the wind and the sea (bow toward 150 deg, where both go,
# so both come from dead astern; the wind over the deck is 11.3 m/s instead of 13.2 m/s): the course that
# gives the X40 the most landable moments in this sea (bench/LANDABILITY.md, docs/decisions/0014-landability-bound.md).
name: sea-state-5-following
description: "WMO sea state 5 in following seas: Hs 3.25 m, Tp 9.01 s, wind 12.3 m/s, vessel heading 150 deg"
waves:
  spectrum: pierson-moskowitz
  hs_m: 3.25
  tp_s: 9.01
  heading_deg: 150.0
  spreading_s: 15.0       # short-crested, cos-2s
vessel:
  rao: bem-usv55
  heading_deg: 150.0
  speed_mps: 1.0
wind:
  mean_mps: 12.3
  direction_deg: 150.0
  sigma_mps: null         # MIL-F-8785C low-altitude intensities from the mean wind
  altitude_m: 10.0
