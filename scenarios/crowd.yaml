# Three people talk over each other: most answers are interrupted (the thesis' alpha cases).
name: crowd
description: three visitors asking at once; frequent interruptions and a recognition failure
duration_s: 40
events:
  - {t: 0.5, arrive: ken, at: [0.7, 1.2, 1.2]}
  - {t: 0.8, arrive: mia, at: [0.0, 1.1, 1.6]}
  - {t: 1.1, arrive: lou, at: [-0.7, 1.25, 1.3]}
  - {t: 3.0, say: "Hello", by: ken}
  - {t: 4.0, say: "Hi there", by: mia}
  - {t: 6.0, say: "Where is the reception?", by: lou}
  - {t: 6.8, say: "Where is the bathroom?", by: ken}
  - {t: 7.5, say: "What is your name?", by: mia}
  - {t: 11.0, say: "Can you dance?", by: lou, heard: "can you"}
  - {t: 13.0, say: "How old are you?", by: ken}
  - {t: 13.9, say: "Do you like sports?", by: lou}
  - {t: 18.0, say: "Where is the exit?", by: mia}
  - {t: 18.6, say: "Where is the elevator?", by: ken}
  - {t: 24.0, say: "Thank you", by: lou}
  - {t: 26.0, leave: lou}
  - {t: 28.0, say: "Goodbye", by: mia}
  - {t: 30.0, say: "Bye bye", by: ken}
