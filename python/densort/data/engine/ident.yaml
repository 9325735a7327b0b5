# densort-engine config: an identification run (docs/identification.md) on the
# in-process plant of scenario thesis_noise. The excitation file is played once,
# from engine time start_s; the arm starts at rest at its start pose, which is
# start_q_deg (the excitation refuses to start anywhere else: status.last_refusal 9).
# Record it with lcm-logger, then: densort ident fit LOG --excitation <the file> -o out/
scenario: scenarios/thesis_noise.yaml
gains: gains/ident.yaml              # CT + PID stiff enough for a fast excitation
controller: ctpid
start_q_deg: [30.126107843325762, -29.344508503277318, 50.82450592372187, -92.53519256051509, 40.53325024870985, 77.57405342882906]
excitation: {file: ident/identification.json, start_s: 1.0}   # 40 periods of 5 s
