# The FSC household commands said in many ways (issue #17): a grammar, as data.
#
# Each intent has `train` patterns (said by every speaker) and `held_out` patterns (said only by
# unseen speakers, never in training): the held-out part uses wordings, verbs and indirect
# requests that no training pattern produces, so leave-phrasing-out accuracy on it says whether
# the sound branch heard the words or only learned the templates.
#
# A pattern expands to every combination of
#   {name}      a slot: one of the phrases listed under `slots` (shared) or the intent's own slots
#   {a|b|}      inline alternatives ("" = leave the word out)
# Spaces are normalised after expansion. Keep sentences short: a clip is one second of MFCC
# (longer sentences are spoken faster to fit, see difvar.audio.corpora).

slots:
  pre: ["", "please", "hey", "okay", "um", "can you", "could you"]
  post: ["", "please", "now", "for me"]
  want: ["I want", "I'd like", "I need"]

intents:
  activate light:
    slots:
      light: ["the light", "the lights", "the lamp", "the light in here"]
      switch_on: ["turn on", "switch on", "put on"]
    train:
      - "{pre} {switch_on} {light} {post}"
      - "{pre} {turn|switch} {light} on {post}"
      - "{lights|lamp|light} on {post}"
      - "{want} {the|} {light|lights} on"
      - "{want} some light"
      - "{pre} give me some light"
      - "{lights|lamp} {please|}"
    held_out:
      - "{pre} light up the room"
      - "it's {too|} dark in here"
      - "I can't see {anything|}"
      - "{pre} brighten the room {up|}"
      - "{lamp|lights} on {right now|at once}"
      - "{let's have|let there be} {some|} light"

  deactivate light:
    slots:
      light: ["the light", "the lights", "the lamp", "the light in here"]
      switch_off: ["turn off", "switch off", "shut off"]
    train:
      - "{pre} {switch_off} {light} {post}"
      - "{pre} {turn|switch} {light} off {post}"
      - "{lights|lamp|light} off {post}"
      - "{want} {the|} {light|lights} off"
      - "{pre} kill the {lights|lamp}"
      - "no more light {please|}"
    held_out:
      - "{pre} {cut|douse} the lights"
      - "it's {too|} bright in here"
      - "{pre} make it dark {in here|}"
      - "lights out {please|}"
      - "{lamp|lights} off {right now|at once}"
      - "{pre} dim the {lights|room}"

  activate music:
    slots:
      music: ["music", "the music", "some music", "a song", "some tunes"]
      switch_on: ["play", "put on", "start", "turn on"]
    train:
      - "{pre} {switch_on} {music} {post}"
      - "{pre} turn the music on"
      - "music on {post}"
      - "{play|start|resume} {post}"
      - "{want} {to hear|} {music|some music}"
      - "{pre} let's have {music|some music}"
    held_out:
      - "{pre} hit play"
      - "it's {too|} quiet in here"
      - "{pre} crank up the {music|tunes}"
      - "{pre} {spin|blast} {some|a} {tunes|song}"
      - "music {right now|at once}"
      - "I'm in the mood for {music|a song}"

  deactivate music:
    slots:
      music: ["music", "the music", "the song", "the tunes"]
      switch_off: ["stop", "pause", "turn off", "switch off"]
    train:
      - "{pre} {switch_off} {music|the music} {post}"
      - "{pre} turn the music off"
      - "music off {post}"
      - "{stop|pause} {post}"
      - "{want} {silence|quiet}"
      - "no more music {please|}"
    held_out:
      - "{pre} {cut|kill} the {music|tunes}"
      - "it's {too|} loud in here"
      - "{pre} {hush|enough music}"
      - "{pre} shut the music {off|up}"
      - "{silence|quiet} {please|right now}"
      - "{pre} mute the {music|song}"

  bring shoes:
    slots:
      shoes: ["my shoes", "the shoes", "shoes"]
      bring: ["bring", "get", "fetch", "bring me", "get me", "fetch me"]
    train:
      - "{pre} {bring} {shoes} {post}"
      - "{shoes} {please|}"
      - "{want} my shoes"
      - "{pre} bring {shoes} to me"
      - "{pre} go get {shoes}"
      - "{where are|I need} my shoes"
    held_out:
      - "{pre} hand me my {shoes|sneakers}"
      - "my feet are cold"
      - "I'm going out, {my shoes|shoes please}"
      - "{pre} pass me {my|the} shoes"
      - "{shoes|sneakers} {right now|at once}"
      - "{pre} grab my {shoes|sneakers}"
