# Two visitors at the reception desk: greetings, directions, an interruption mid-answer,
# a misheard question, a speaker change, and a visitor leaving.
name: reception
description: two visitors; bob interrupts amy's directions; one question is misheard
duration_s: 45
events:
  - {t: 0.5, arrive: amy, at: [0.5, 1.15, 1.3]}
  - {t: 3.0, say: "Hello", by: amy}
  - {t: 6.0, say: "What is your name?", by: amy}
  - {t: 9.5, say: "My name is Amy", by: amy}
  - {t: 12.0, arrive: bob, at: [-0.6, 1.25, 1.5]}
  - {t: 14.0, say: "Where is the bathroom?", by: amy}
  - {t: 15.2, say: "Excuse me, where is the exit?", by: bob}     # interrupts the bathroom answer
  - {t: 20.0, say: "Where is the elevator?", by: amy, heard: "wear is the hell of a tor"}
  - {t: 23.0, say: "Where is the elevator?", by: amy}
  - {t: 28.0, move: bob, to: [-0.3, 1.25, 1.1]}
  - {t: 29.0, say: "How old are you?", by: bob}
  - {t: 30.0, say: "Do you like sports?", by: bob}                # before the age answer ends
  - {t: 36.0, say: "Thank you, goodbye", by: amy}
  - {t: 38.0, leave: amy}
  - {t: 40.0, say: "Goodbye", by: bob}
