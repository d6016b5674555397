# An example user catalog (README "Object catalog"): three categories the package does not have,
# two objects each. Used by tests/test_detect_generated.py and `moo bench-detector --catalog` for
# the "user catalog objects" row. Load it with load_catalog(["tests/data/user_catalog.yaml"]).
format: 1
name: example-user-catalog
categories:
  rolling_pin: {noun: rolling pin, synonyms: [wooden rolling pin, pin for rolling dough], builder: rod,
                params: {length: 0.15, r: 0.014, end: cap, end_color: brown}, mass: 0.12, shape: elongated,
                skills: {pick: [target], move_near: [target, reference]}}
  hockey_puck: {noun: hockey puck, synonyms: [ice hockey puck, rubber puck], builder: can,
                params: {r: 0.034, h: 0.025}, mass: 0.16, shape: cylinder,
                skills: {pick: [target], move_near: [target, reference]}}
  salt_shaker: {noun: salt shaker, synonyms: [salt cellar, shaker with a silver cap], builder: bottle,
                params: {r: 0.02, h: 0.09, neck: 0.8, cap: silver}, mass: 0.08, shape: cylinder,
                skills: {pick: [target], move_near: [target, reference], knock_over: [target]}}
objects:
  - {id: tan_rolling_pin, name: tan rolling pin, category: rolling_pin, color: tan, split: unseen_category,
     look: {color: tan}, descriptions: [tan rolling pin, tan wooden rolling pin, tan pin for rolling dough]}
  - {id: white_rolling_pin, name: white rolling pin, category: rolling_pin, color: white, split: unseen_category,
     look: {color: white, end_color: red}, descriptions: [white rolling pin, white marble rolling pin, white pin for rolling dough]}
  - {id: black_hockey_puck, name: black hockey puck, category: hockey_puck, color: black, split: unseen_category,
     look: {color: black, label: black, top: black}, descriptions: [black hockey puck, black ice hockey puck, black rubber puck]}
  - {id: orange_hockey_puck, name: orange hockey puck, category: hockey_puck, color: orange, split: unseen_category,
     look: {color: orange, label: orange, top: orange}, descriptions: [orange hockey puck, orange ice hockey puck, orange rubber puck]}
  - {id: white_salt_shaker, name: white salt shaker, category: salt_shaker, color: white, split: unseen_category,
     look: {color: white, label: white}, descriptions: [white salt shaker, white salt cellar, white shaker with a silver cap]}
  - {id: red_salt_shaker, name: red salt shaker, category: salt_shaker, color: red, split: unseen_category,
     look: {color: red, label: red}, descriptions: [red salt shaker, red salt cellar, red shaker with a silver cap]}
