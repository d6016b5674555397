# openmoo object catalog (format 1).
#
# categories: how a kind of object is built (builder + parameters from openmoo/catalog/shapes.py),
#   its mass (kg), its shape word, and the skills it can take part in with its roles:
#   target = the object acted on (X), reference = Y of 'move X near Y', container = Y of 'place X into Y'.
# objects: one per line. split = core (training, every eligible skill) | diverse (training, pick only)
#   | unseen_object (evaluation: new instance of a training category) | unseen_category (evaluation:
#   a category never trained on) | open_world (extra objects for the robustness evaluation).
#   eval_seen: part of the 'seen' evaluation set. look: builder colour parameters.
#   descriptions: the detector prompt first ("An image of a <prompt>"), then paraphrases.
format: 1
name: openmoo-default
size_scale: {small: 0.85, medium: 1.0, large: 1.15}
categories:
  soda_can:
    noun: soda can
    synonyms: [can of soda, soda]
    builder: can
    params: {}
    mass: 0.12
    shape: cylinder
    skills:
      pick: [target]
      move_near: [target, reference]
      knock_over: [target]
      place_upright: [target]
  water_bottle:
    noun: water bottle
    synonyms: [bottle of water, plastic bottle]
    builder: bottle
    params: {}
    mass: 0.15
    shape: cylinder
    skills:
      pick: [target]
      move_near: [target, reference]
      knock_over: [target]
      place_upright: [target]
  soap_bottle:
    noun: soap bottle
    synonyms: [bottle of soap, hand soap]
    builder: bottle
    params: {r: 0.028, h: 0.16, neck: 0.3}
    mass: 0.12
    shape: cylinder
    skills:
      pick: [target]
      move_near: [target, reference]
      knock_over: [target]
      place_upright: [target]
  bowl:
    noun: bowl
    synonyms: [dish bowl, plastic bowl]
    builder: bowl
    params: {}
    mass: 0.2
    shape: bowl
    skills:
      move_near: [reference]
      place_into: [container]
  bin:
    noun: bin
    synonyms: [plastic bin, storage bin]
    builder: bin
    params: {}
    mass: 0.25
    shape: box
    skills:
      move_near: [reference]
      place_into: [container]
  apple:
    noun: apple
    synonyms: [apple fruit, piece of fruit]
    builder: fruit
    params: {r: 0.034}
    mass: 0.1
    shape: sphere
    skills:
      pick: [target]
      move_near: [target, reference]
      place_into: [target]
  orange_fruit:
    noun: orange
    synonyms: [orange fruit, citrus fruit]
    builder: fruit
    params: {r: 0.035, stem: green, leaf: null}
    mass: 0.12
    shape: sphere
    skills:
      pick: [target]
      move_near: [target, reference]
      place_into: [target]
  banana:
    noun: banana
    synonyms: [banana fruit, ripe banana]
    builder: banana
    params: {}
    mass: 0.1
    shape: curved
    skills:
      pick: [target]
      move_near: [target, reference]
  tennis_ball:
    noun: tennis ball
    synonyms: [ball for tennis, fuzzy ball]
    builder: ball
    params: {r: 0.032}
    mass: 0.06
    shape: sphere
    skills:
      pick: [target]
      move_near: [target, reference]
      place_into: [target]
  rubber_ball:
    noun: rubber ball
    synonyms: [bouncy ball, toy ball]
    builder: ball
    params: {r: 0.03}
    mass: 0.06
    shape: sphere
    skills:
      pick: [target]
      move_near: [target, reference]
      place_into: [target]
  dumbbell:
    noun: dumbbell
    synonyms: [hand weight, small dumbbell]
    builder: dumbbell
    params: {}
    mass: 0.25
    shape: composite
    skills:
      pick: [target]
      move_near: [target, reference]
  sponge:
    noun: sponge
    synonyms: [kitchen sponge, cleaning sponge]
    builder: box
    params: {sx: 0.028, sy: 0.045, sz: 0.016, top: dark_green}
    mass: 0.03
    shape: box
    skills:
      pick: [target]
      move_near: [target, reference]
      place_into: [target]
  chip_bag:
    noun: chip bag
    synonyms: [bag of chips, snack bag]
    builder: box
    params: {sx: 0.034, sy: 0.058, sz: 0.017, stripes: 3}
    mass: 0.05
    shape: box
    skills:
      pick: [target]
      move_near: [target, reference]
  block:
    noun: toy block
    synonyms: [wooden block, cube]
    builder: box
    params: {sx: 0.022, sy: 0.022, sz: 0.022}
    mass: 0.05
    shape: cube
    skills:
      pick: [target]
      move_near: [target, reference]
      place_into: [target]
  mug:
    noun: mug
    synonyms: [coffee mug, cup]
    builder: mug
    params: {}
    mass: 0.15
    shape: cylinder
    skills:
      pick: [target]
      move_near: [target, reference]
  cereal_box:
    noun: cereal box
    synonyms: [box of cereal, breakfast box]
    builder: box
    params: {sx: 0.024, sy: 0.055, sz: 0.085, stripes: 2}
    mass: 0.1
    shape: box
    skills:
      pick: [target]
      move_near: [target, reference]
      knock_over: [target]
  carrot:
    noun: carrot
    synonyms: [garden carrot, root vegetable]
    builder: rod
    params: {length: 0.14, r: 0.016, taper: 0.5, end: leaves}
    mass: 0.05
    shape: elongated
    skills:
      pick: [target]
      move_near: [target, reference]
  cucumber:
    noun: cucumber
    synonyms: [garden cucumber, long cucumber]
    builder: rod
    params: {length: 0.15, r: 0.018, end: cap, end_color: lime}
    mass: 0.1
    shape: elongated
    skills:
      pick: [target]
      move_near: [target, reference]
  marker:
    noun: marker
    synonyms: [marker pen, felt pen]
    builder: rod
    params: {length: 0.13, r: 0.01, cap: white, cap_len: 0.035}
    mass: 0.02
    shape: elongated
    skills:
      pick: [target]
      move_near: [target, reference]
  lemon:
    noun: lemon
    synonyms: [lemon fruit, citrus]
    builder: ellipsoid
    params: {rx: 0.032, ry: 0.024, rz: 0.024, tip: lime}
    mass: 0.07
    shape: ellipsoid
    skills:
      pick: [target]
      move_near: [target, reference]
      place_into: [target]
  egg:
    noun: egg
    synonyms: [chicken egg, hen egg]
    builder: ellipsoid
    params: {rx: 0.027, ry: 0.02, rz: 0.02}
    mass: 0.05
    shape: ellipsoid
    skills:
      pick: [target]
      move_near: [target, reference]
      place_into: [target]
  potato:
    noun: potato
    synonyms: [raw potato, spud]
    builder: ellipsoid
    params: {rx: 0.04, ry: 0.028, rz: 0.024}
    mass: 0.12
    shape: ellipsoid
    skills:
      pick: [target]
      move_near: [target, reference]
      place_into: [target]
  tomato:
    noun: tomato
    synonyms: [ripe tomato, tomato fruit]
    builder: fruit
    params: {r: 0.03, squash: 0.8, stem: green}
    mass: 0.08
    shape: sphere
    skills:
      pick: [target]
      move_near: [target, reference]
      place_into: [target]
  pear:
    noun: pear
    synonyms: [pear fruit, ripe pear]
    builder: pear
    params: {r: 0.03}
    mass: 0.1
    shape: composite
    skills:
      pick: [target]
      move_near: [target, reference]
      place_into: [target]
  rubber_duck:
    noun: rubber duck
    synonyms: [toy duck, bath duck]
    builder: duck
    params: {}
    mass: 0.04
    shape: composite
    skills:
      pick: [target]
      move_near: [target, reference]
      place_into: [target]
  toy_car:
    noun: toy car
    synonyms: [model car, little car]
    builder: toy_car
    params: {}
    mass: 0.06
    shape: composite
    skills:
      pick: [target]
      move_near: [target, reference]
  donut:
    noun: donut
    synonyms: [doughnut, frosted donut]
    builder: donut
    params: {}
    mass: 0.05
    shape: ring
    skills:
      pick: [target]
      move_near: [target, reference]
  cupcake:
    noun: cupcake
    synonyms: [muffin, frosted cupcake]
    builder: cupcake
    params: {}
    mass: 0.05
    shape: composite
    skills:
      pick: [target]
      move_near: [target, reference]
      place_into: [target]
  lego_brick:
    noun: lego brick
    synonyms: [toy brick, building brick]
    builder: brick
    params: {}
    mass: 0.02
    shape: box
    skills:
      pick: [target]
      move_near: [target, reference]
      place_into: [target]
  tissue_box:
    noun: tissue box
    synonyms: [box of tissues, kleenex box]
    builder: box
    params: {sx: 0.035, sy: 0.055, sz: 0.04, top: white}
    mass: 0.08
    shape: box
    skills:
      pick: [target]
      move_near: [target, reference]
  jar:
    noun: jar
    synonyms: [glass jar, jam jar]
    builder: jar
    params: {}
    mass: 0.2
    shape: cylinder
    skills:
      pick: [target]
      move_near: [target, reference]
  chocolate_bar:
    noun: chocolate bar
    synonyms: [candy bar, bar of chocolate]
    builder: box
    params: {sx: 0.018, sy: 0.06, sz: 0.008, stripes: 1}
    mass: 0.04
    shape: box
    skills:
      pick: [target]
      move_near: [target, reference]
  remote:
    noun: remote control
    synonyms: [tv remote, remote]
    builder: box
    params: {sx: 0.018, sy: 0.06, sz: 0.01, top: gray}
    mass: 0.06
    shape: box
    skills:
      pick: [target]
      move_near: [target, reference]
  soap_bar:
    noun: soap bar
    synonyms: [bar of soap, soap]
    builder: ellipsoid
    params: {rx: 0.035, ry: 0.024, rz: 0.014}
    mass: 0.06
    shape: ellipsoid
    skills:
      pick: [target]
      move_near: [target, reference]
      place_into: [target]
  baseball:
    noun: baseball
    synonyms: [base ball, ball with red stitches]
    builder: ball
    params: {r: 0.032, seam: red}
    mass: 0.07
    shape: sphere
    skills:
      pick: [target]
      move_near: [target, reference]
      place_into: [target]
  eggplant:
    noun: eggplant
    synonyms: [aubergine, vegetable with a green stem]
    builder: capsule_veg
    params: {}
    mass: 0.12
    shape: elongated
    skills:
      pick: [target]
      move_near: [target, reference]
  candle:
    noun: candle
    synonyms: [wax candle, pillar candle]
    builder: candle
    params: {}
    mass: 0.1
    shape: cylinder
    skills:
      pick: [target]
      move_near: [target, reference]
      knock_over: [target]
      place_upright: [target]
  thermos:
    noun: thermos
    synonyms: [flask, travel bottle]
    builder: thermos
    params: {}
    mass: 0.15
    shape: cylinder
    skills:
      pick: [target]
      move_near: [target, reference]
      knock_over: [target]
      place_upright: [target]
  strawberry:
    noun: strawberry
    synonyms: [berry, berry with yellow seeds]
    builder: strawberry
    params: {}
    mass: 0.03
    shape: composite
    skills:
      pick: [target]
      move_near: [target, reference]
      place_into: [target]
  teddy_bear:
    noun: teddy bear
    synonyms: [stuffed bear, plush toy]
    builder: teddy
    params: {}
    mass: 0.06
    shape: composite
    skills:
      pick: [target]
      move_near: [target, reference]
      place_into: [target]
  bell_pepper:
    noun: bell pepper
    synonyms: [pepper, capsicum]
    builder: pepper
    params: {}
    mass: 0.08
    shape: composite
    skills:
      pick: [target]
      move_near: [target, reference]
      place_into: [target]
  basket:
    noun: basket
    synonyms: [wicker basket, woven basket]
    builder: bin
    params: {sx: 0.08, sy: 0.07}
    mass: 0.2
    shape: box
    skills:
      move_near: [reference]
      place_into: [container]
  avocado:
    noun: avocado
    synonyms: [avocado fruit, avocado with a brown stem]
    builder: pear
    params: {r: 0.028}
    mass: 0.1
    shape: composite
    skills:
      pick: [target]
      move_near: [target, reference]
      place_into: [target]
  peach:
    noun: peach
    synonyms: [peach fruit, ripe peach]
    builder: fruit
    params: {r: 0.032}
    mass: 0.1
    shape: sphere
    skills:
      pick: [target]
      move_near: [target, reference]
      place_into: [target]
  flashlight:
    noun: flashlight
    synonyms: [torch, pocket flashlight]
    builder: rod
    params: {length: 0.13, r: 0.014, end: head, end_color: silver}
    mass: 0.1
    shape: elongated
    skills:
      pick: [target]
      move_near: [target, reference]
  chess_piece:
    noun: chess pawn
    synonyms: [pawn, chess piece]
    builder: pawn
    params: {}
    mass: 0.05
    shape: composite
    skills:
      pick: [target]
      move_near: [target, reference]
  trophy:
    noun: trophy
    synonyms: [award cup, prize cup]
    builder: trophy
    params: {}
    mass: 0.15
    shape: composite
    skills:
      pick: [target]
      move_near: [target, reference]
  pineapple:
    noun: pineapple
    synonyms: [tropical fruit, pine apple]
    builder: pineapple
    params: {}
    mass: 0.12
    shape: ellipsoid
    skills:
      pick: [target]
      move_near: [target, reference]
      place_into: [target]
objects:
  - {id: red_soda_can, name: red soda can, category: soda_can, color: red, size: medium, split: core, eval_seen: true, look: {color: red}, descriptions: [red soda can, red can of soda, red soda]}
  - {id: blue_soda_can, name: blue soda can, category: soda_can, color: blue, size: medium, split: core, eval_seen: true, look: {color: blue}, descriptions: [blue soda can, blue can of soda, blue soda]}
  - {id: silver_soda_can, name: silver soda can, category: soda_can, color: silver, size: medium, split: diverse, eval_seen: true, look: {color: silver, label: red}, descriptions: [silver soda can, silver can of soda, silver soda]}
  - {id: green_soda_can, name: green soda can, category: soda_can, color: green, size: medium, split: diverse, look: {color: green}, descriptions: [green soda can, green can of soda, green soda]}
  - {id: orange_soda_can, name: orange soda can, category: soda_can, color: orange, size: medium, split: diverse, eval_seen: true, look: {color: orange}, descriptions: [orange soda can, orange can of soda, orange soda]}
  - {id: yellow_soda_can, name: yellow soda can, category: soda_can, color: yellow, size: medium, split: diverse, look: {color: yellow, label: red}, descriptions: [yellow soda can, yellow can of soda, yellow soda]}
  - {id: purple_soda_can, name: purple soda can, category: soda_can, color: purple, size: medium, split: unseen_object, look: {color: purple}, descriptions: [purple soda can, purple can of soda, purple soda]}
  - {id: black_soda_can, name: black soda can, category: soda_can, color: black, size: medium, split: unseen_object, look: {color: black, label: gold}, descriptions: [black soda can, black can of soda, black soda]}
  - {id: green_water_bottle, name: green water bottle, category: water_bottle, color: green, size: medium, split: core, eval_seen: true, look: {color: green}, descriptions: [green water bottle, green bottle of water, green plastic bottle]}
  - {id: white_water_bottle, name: white water bottle, category: water_bottle, color: white, size: medium, split: core, eval_seen: true, look: {color: white, label: blue, cap: blue}, descriptions: [white water bottle, white bottle of water, white plastic bottle]}
  - {id: blue_water_bottle, name: blue water bottle, category: water_bottle, color: blue, size: medium, split: diverse, eval_seen: true, look: {color: light_blue, cap: blue}, descriptions: [blue water bottle, blue bottle of water, blue plastic bottle]}
  - {id: clear_water_bottle, name: clear water bottle, category: water_bottle, color: clear, size: medium, split: diverse, look: {color: silver, cap: white, label: green}, descriptions: [clear water bottle, clear bottle of water, clear plastic bottle]}
  - {id: pink_water_bottle, name: pink water bottle, category: water_bottle, color: pink, size: medium, split: unseen_object, look: {color: pink}, descriptions: [pink water bottle, pink bottle of water, pink plastic bottle]}
  - {id: orange_water_bottle, name: orange water bottle, category: water_bottle, color: orange, size: medium, split: unseen_object, look: {color: orange, cap: black}, descriptions: [orange water bottle, orange bottle of water, orange plastic bottle]}
  - {id: pink_soap_bottle, name: pink soap bottle, category: soap_bottle, color: pink, size: medium, split: diverse, eval_seen: true, look: {color: pink, cap: white}, descriptions: [pink soap bottle, pink bottle of soap, pink hand soap]}
  - {id: blue_soap_bottle, name: blue soap bottle, category: soap_bottle, color: blue, size: medium, split: diverse, look: {color: blue, cap: white}, descriptions: [blue soap bottle, blue bottle of soap, blue hand soap]}
  - {id: purple_soap_bottle, name: purple soap bottle, category: soap_bottle, color: purple, size: medium, split: unseen_object, look: {color: purple, cap: white}, descriptions: [purple soap bottle, purple bottle of soap, purple hand soap]}
  - {id: blue_plastic_bowl, name: blue plastic bowl, category: bowl, color: blue plastic, size: medium, split: core, eval_seen: true, look: {color: blue}, descriptions: [blue plastic bowl, blue plastic dish bowl, blue bowl made of plastic]}
  - {id: white_bowl, name: white bowl, category: bowl, color: white, size: medium, split: core, eval_seen: true, look: {color: white, inner: cream}, descriptions: [white bowl, white dish bowl, white plastic bowl]}
  - {id: red_bowl, name: red bowl, category: bowl, color: red, size: medium, split: diverse, eval_seen: true, look: {color: red}, descriptions: [red bowl, red dish bowl, red plastic bowl]}
  - {id: green_bowl, name: green bowl, category: bowl, color: green, size: medium, split: unseen_object, look: {color: green}, descriptions: [green bowl, green dish bowl, green plastic bowl]}
  - {id: gray_bin, name: gray bin, category: bin, color: gray, size: medium, split: core, eval_seen: true, look: {color: gray}, descriptions: [gray bin, gray plastic bin, gray storage bin]}
  - {id: blue_bin, name: blue bin, category: bin, color: blue, size: medium, split: diverse, eval_seen: true, look: {color: blue}, descriptions: [blue bin, blue plastic bin, blue storage bin]}
  - {id: yellow_bin, name: yellow bin, category: bin, color: yellow, size: medium, split: unseen_object, look: {color: yellow}, descriptions: [yellow bin, yellow plastic bin, yellow storage bin]}
  - {id: red_apple, name: red apple, category: apple, color: red, size: medium, split: core, eval_seen: true, look: {color: red}, descriptions: [red apple, red apple fruit, red piece of fruit]}
  - {id: green_apple, name: green apple, category: apple, color: green, size: medium, split: diverse, eval_seen: true, look: {color: lime}, descriptions: [green apple, green apple fruit, green piece of fruit]}
  - {id: yellow_apple, name: yellow apple, category: apple, color: yellow, size: medium, split: diverse, look: {color: yellow}, descriptions: [yellow apple, yellow apple fruit, yellow piece of fruit]}
  - {id: dark_red_apple, name: dark red apple, category: apple, color: dark red, size: medium, split: diverse, look: {color: dark_red}, descriptions: [dark red apple, dark red apple fruit, dark red piece of fruit]}
  - {id: orange, name: orange, category: orange_fruit, color: orange, size: medium, split: core, eval_seen: true, look: {color: orange}, descriptions: [orange, orange fruit, citrus fruit]}
  - {id: small_orange, name: small orange, category: orange_fruit, color: orange, size: small, split: diverse, look: {color: orange}, descriptions: [small orange, small orange fruit, small citrus fruit]}
  - {id: yellow_banana, name: yellow banana, category: banana, color: yellow, size: medium, split: core, eval_seen: true, look: {color: yellow}, descriptions: [yellow banana, yellow banana fruit, yellow ripe banana]}
  - {id: green_banana, name: green banana, category: banana, color: green, size: medium, split: diverse, eval_seen: true, look: {color: lime, tip: dark_green}, descriptions: [green banana, green banana fruit, green unripe banana]}
  - {id: brown_banana, name: brown banana, category: banana, color: brown, size: medium, split: diverse, look: {color: tan, tip: brown}, descriptions: [brown banana, brown banana fruit, brown ripe banana]}
  - {id: green_tennis_ball, name: green tennis ball, category: tennis_ball, color: green, size: medium, split: core, eval_seen: true, look: {color: lime, seam: white}, descriptions: [green tennis ball, green ball for tennis, green fuzzy ball]}
  - {id: yellow_tennis_ball, name: yellow tennis ball, category: tennis_ball, color: yellow, size: medium, split: diverse, eval_seen: true, look: {color: yellow, seam: white}, descriptions: [yellow tennis ball, yellow ball for tennis, yellow fuzzy ball]}
  - {id: orange_tennis_ball, name: orange tennis ball, category: tennis_ball, color: orange, size: medium, split: diverse, look: {color: orange, seam: white}, descriptions: [orange tennis ball, orange ball for tennis, orange fuzzy ball]}
  - {id: pink_tennis_ball, name: pink tennis ball, category: tennis_ball, color: pink, size: medium, split: unseen_object, look: {color: pink, seam: white}, descriptions: [pink tennis ball, pink ball for tennis, pink fuzzy ball]}
  - {id: red_rubber_ball, name: red rubber ball, category: rubber_ball, color: red, size: medium, split: diverse, eval_seen: true, look: {color: red}, descriptions: [red rubber ball, red bouncy ball, red toy ball]}
  - {id: blue_rubber_ball, name: blue rubber ball, category: rubber_ball, color: blue, size: medium, split: diverse, look: {color: blue}, descriptions: [blue rubber ball, blue bouncy ball, blue toy ball]}
  - {id: purple_rubber_ball, name: purple rubber ball, category: rubber_ball, color: purple, size: medium, split: diverse, look: {color: purple}, descriptions: [purple rubber ball, purple bouncy ball, purple toy ball]}
  - {id: small_white_rubber_ball, name: small white rubber ball, category: rubber_ball, color: white, size: small, split: diverse, look: {color: white}, descriptions: [small white rubber ball, white bouncy ball, white toy ball]}
  - {id: black_rubber_ball, name: black rubber ball, category: rubber_ball, color: black, size: medium, split: unseen_object, look: {color: black}, descriptions: [black rubber ball, black bouncy ball, black toy ball]}
  - {id: purple_dumbbell, name: purple dumbbell, category: dumbbell, color: purple, size: medium, split: core, eval_seen: true, look: {color: purple}, descriptions: [purple dumbbell, purple hand weight, purple small dumbbell]}
  - {id: black_dumbbell, name: black dumbbell, category: dumbbell, color: black, size: medium, split: diverse, eval_seen: true, look: {color: black}, descriptions: [black dumbbell, black hand weight, black small dumbbell]}
  - {id: blue_dumbbell, name: blue dumbbell, category: dumbbell, color: blue, size: medium, split: diverse, look: {color: blue}, descriptions: [blue dumbbell, blue hand weight, blue small dumbbell]}
  - {id: pink_dumbbell, name: pink dumbbell, category: dumbbell, color: pink, size: medium, split: diverse, look: {color: pink}, descriptions: [pink dumbbell, pink hand weight, pink small dumbbell]}
  - {id: red_dumbbell, name: red dumbbell, category: dumbbell, color: red, size: medium, split: unseen_object, look: {color: red}, descriptions: [red dumbbell, red hand weight, red small dumbbell]}
  - {id: yellow_sponge, name: yellow sponge, category: sponge, color: yellow, size: medium, split: core, eval_seen: true, look: {color: yellow}, descriptions: [yellow sponge, yellow kitchen sponge, yellow cleaning sponge]}
  - {id: blue_sponge, name: blue sponge, category: sponge, color: blue, size: medium, split: diverse, eval_seen: true, look: {color: blue}, descriptions: [blue sponge, blue kitchen sponge, blue cleaning sponge]}
  - {id: pink_sponge, name: pink sponge, category: sponge, color: pink, size: medium, split: diverse, look: {color: pink}, descriptions: [pink sponge, pink kitchen sponge, pink cleaning sponge]}
  - {id: orange_sponge, name: orange sponge, category: sponge, color: orange, size: medium, split: diverse, look: {color: orange}, descriptions: [orange sponge, orange kitchen sponge, orange cleaning sponge]}
  - {id: white_sponge, name: white sponge, category: sponge, color: white, size: medium, split: unseen_object, look: {color: white}, descriptions: [white sponge, white kitchen sponge, white cleaning sponge]}
  - {id: blue_chip_bag, name: blue chip bag, category: chip_bag, color: blue, size: medium, split: core, eval_seen: true, look: {color: blue, stripe: yellow}, descriptions: [blue chip bag, blue bag of chips, blue snack bag]}
  - {id: red_chip_bag, name: red chip bag, category: chip_bag, color: red, size: medium, split: diverse, eval_seen: true, look: {color: red, stripe: yellow}, descriptions: [red chip bag, red bag of chips, red snack bag]}
  - {id: green_chip_bag, name: green chip bag, category: chip_bag, color: green, size: medium, split: diverse, look: {color: green, stripe: white}, descriptions: [green chip bag, green bag of chips, green snack bag]}
  - {id: yellow_chip_bag, name: yellow chip bag, category: chip_bag, color: yellow, size: medium, split: diverse, look: {color: yellow, stripe: red}, descriptions: [yellow chip bag, yellow bag of chips, yellow snack bag]}
  - {id: orange_chip_bag, name: orange chip bag, category: chip_bag, color: orange, size: medium, split: unseen_object, look: {color: orange, stripe: white}, descriptions: [orange chip bag, orange bag of chips, orange snack bag]}
  - {id: red_toy_block, name: red toy block, category: block, color: red, size: medium, split: core, eval_seen: true, look: {color: red}, descriptions: [red toy block, red wooden block, red cube]}
  - {id: blue_toy_block, name: blue toy block, category: block, color: blue, size: medium, split: diverse, eval_seen: true, look: {color: blue}, descriptions: [blue toy block, blue wooden block, blue cube]}
  - {id: green_toy_block, name: green toy block, category: block, color: green, size: medium, split: diverse, eval_seen: true, look: {color: green}, descriptions: [green toy block, green wooden block, green cube]}
  - {id: yellow_toy_block, name: yellow toy block, category: block, color: yellow, size: medium, split: diverse, look: {color: yellow}, descriptions: [yellow toy block, yellow wooden block, yellow cube]}
  - {id: orange_toy_block, name: orange toy block, category: block, color: orange, size: medium, split: diverse, look: {color: orange}, descriptions: [orange toy block, orange wooden block, orange cube]}
  - {id: small_white_toy_block, name: small white toy block, category: block, color: white, size: small, split: diverse, look: {color: white}, descriptions: [small white toy block, white wooden block, white cube]}
  - {id: purple_toy_block, name: purple toy block, category: block, color: purple, size: medium, split: unseen_object, look: {color: purple}, descriptions: [purple toy block, purple wooden block, purple cube]}
  - {id: pink_toy_block, name: pink toy block, category: block, color: pink, size: medium, split: unseen_object, look: {color: pink}, descriptions: [pink toy block, pink wooden block, pink cube]}
  - {id: white_mug, name: white mug, category: mug, color: white, size: medium, split: core, eval_seen: true, look: {color: white}, descriptions: [white mug, white coffee mug, white cup]}
  - {id: black_mug, name: black mug, category: mug, color: black, size: medium, split: diverse, eval_seen: true, look: {color: black, inner: brown}, descriptions: [black mug, black coffee mug, black cup]}
  - {id: red_mug, name: red mug, category: mug, color: red, size: medium, split: diverse, look: {color: red}, descriptions: [red mug, red coffee mug, red cup]}
  - {id: blue_mug, name: blue mug, category: mug, color: blue, size: medium, split: diverse, look: {color: blue}, descriptions: [blue mug, blue coffee mug, blue cup]}
  - {id: green_mug, name: green mug, category: mug, color: green, size: medium, split: unseen_object, look: {color: green}, descriptions: [green mug, green coffee mug, green cup]}
  - {id: red_cereal_box, name: red cereal box, category: cereal_box, color: red, size: medium, split: diverse, eval_seen: true, look: {color: red, stripe: white}, descriptions: [red cereal box, red box of cereal, red breakfast box]}
  - {id: yellow_cereal_box, name: yellow cereal box, category: cereal_box, color: yellow, size: medium, split: diverse, look: {color: yellow, stripe: blue}, descriptions: [yellow cereal box, yellow box of cereal, yellow breakfast box]}
  - {id: blue_cereal_box, name: blue cereal box, category: cereal_box, color: blue, size: medium, split: diverse, look: {color: blue, stripe: white}, descriptions: [blue cereal box, blue box of cereal, blue breakfast box]}
  - {id: green_cereal_box, name: green cereal box, category: cereal_box, color: green, size: medium, split: unseen_object, look: {color: green, stripe: yellow}, descriptions: [green cereal box, green box of cereal, green breakfast box]}
  - {id: orange_carrot, name: orange carrot, category: carrot, color: orange, size: medium, split: diverse, eval_seen: true, look: {color: orange}, descriptions: [orange carrot, orange garden carrot, orange root vegetable]}
  - {id: yellow_carrot, name: yellow carrot, category: carrot, color: yellow, size: medium, split: diverse, look: {color: yellow}, descriptions: [yellow carrot, yellow garden carrot, yellow root vegetable]}
  - {id: purple_carrot, name: purple carrot, category: carrot, color: purple, size: medium, split: unseen_object, look: {color: purple}, descriptions: [purple carrot, purple garden carrot, purple root vegetable]}
  - {id: green_cucumber, name: green cucumber, category: cucumber, color: green, size: medium, split: diverse, eval_seen: true, look: {color: dark_green}, descriptions: [green cucumber, green garden cucumber, green long cucumber]}
  - {id: light_green_cucumber, name: light green cucumber, category: cucumber, color: light green, size: medium, split: diverse, look: {color: lime, end_color: dark_green}, descriptions: [light green cucumber, light green garden cucumber, light green long cucumber]}
  - {id: red_marker, name: red marker, category: marker, color: red, size: medium, split: diverse, eval_seen: true, look: {color: red}, descriptions: [red marker, red marker pen, red felt pen]}
  - {id: blue_marker, name: blue marker, category: marker, color: blue, size: medium, split: diverse, look: {color: blue}, descriptions: [blue marker, blue marker pen, blue felt pen]}
  - {id: black_marker, name: black marker, category: marker, color: black, size: medium, split: diverse, look: {color: black}, descriptions: [black marker, black marker pen, black felt pen]}
  - {id: yellow_marker, name: yellow marker, category: marker, color: yellow, size: medium, split: diverse, look: {color: yellow, cap: black}, descriptions: [yellow marker, yellow marker pen, yellow felt pen]}
  - {id: green_marker, name: green marker, category: marker, color: green, size: medium, split: unseen_object, look: {color: green}, descriptions: [green marker, green marker pen, green felt pen]}
  - {id: yellow_lemon, name: yellow lemon, category: lemon, color: yellow, size: medium, split: diverse, eval_seen: true, look: {color: yellow}, descriptions: [yellow lemon, yellow lemon fruit, yellow citrus]}
  - {id: green_lemon, name: green lemon, category: lemon, color: green, size: medium, split: diverse, look: {color: lime, tip: dark_green}, descriptions: [green lemon, green lemon fruit, green citrus]}
  - {id: white_egg, name: white egg, category: egg, color: white, size: medium, split: diverse, eval_seen: true, look: {color: white}, descriptions: [white egg, white chicken egg, white hen egg]}
  - {id: brown_egg, name: brown egg, category: egg, color: brown, size: medium, split: diverse, look: {color: tan}, descriptions: [brown egg, brown chicken egg, brown hen egg]}
  - {id: brown_potato, name: brown potato, category: potato, color: brown, size: medium, split: diverse, look: {color: tan}, descriptions: [brown potato, brown raw potato, brown spud]}
  - {id: red_tomato, name: red tomato, category: tomato, color: red, size: medium, split: diverse, eval_seen: true, look: {color: red}, descriptions: [red tomato, red ripe tomato, red tomato fruit]}
  - {id: yellow_tomato, name: yellow tomato, category: tomato, color: yellow, size: medium, split: diverse, look: {color: yellow}, descriptions: [yellow tomato, yellow ripe tomato, yellow tomato fruit]}
  - {id: small_green_tomato, name: small green tomato, category: tomato, color: green, size: small, split: diverse, look: {color: green, stem: dark_green}, descriptions: [small green tomato, green ripe tomato, green tomato fruit]}
  - {id: green_pear, name: green pear, category: pear, color: green, size: medium, split: diverse, eval_seen: true, look: {color: lime}, descriptions: [green pear, green pear fruit, green ripe pear]}
  - {id: yellow_pear, name: yellow pear, category: pear, color: yellow, size: medium, split: diverse, look: {color: yellow}, descriptions: [yellow pear, yellow pear fruit, yellow ripe pear]}
  - {id: brown_pear, name: brown pear, category: pear, color: brown, size: medium, split: diverse, look: {color: tan}, descriptions: [brown pear, brown pear fruit, brown ripe pear]}
  - {id: yellow_rubber_duck, name: yellow rubber duck, category: rubber_duck, color: yellow, size: medium, split: diverse, eval_seen: true, look: {color: yellow}, descriptions: [yellow rubber duck, yellow toy duck, yellow bath duck]}
  - {id: pink_rubber_duck, name: pink rubber duck, category: rubber_duck, color: pink, size: medium, split: diverse, look: {color: pink}, descriptions: [pink rubber duck, pink toy duck, pink bath duck]}
  - {id: blue_rubber_duck, name: blue rubber duck, category: rubber_duck, color: blue, size: medium, split: diverse, look: {color: light_blue}, descriptions: [blue rubber duck, blue toy duck, blue bath duck]}
  - {id: red_rubber_duck, name: red rubber duck, category: rubber_duck, color: red, size: medium, split: unseen_object, look: {color: red}, descriptions: [red rubber duck, red toy duck, red bath duck]}
  - {id: red_toy_car, name: red toy car, category: toy_car, color: red, size: medium, split: diverse, look: {color: red}, descriptions: [red toy car, red model car, red little car]}
  - {id: blue_toy_car, name: blue toy car, category: toy_car, color: blue, size: medium, split: diverse, look: {color: blue}, descriptions: [blue toy car, blue model car, blue little car]}
  - {id: yellow_toy_car, name: yellow toy car, category: toy_car, color: yellow, size: medium, split: diverse, look: {color: yellow}, descriptions: [yellow toy car, yellow model car, yellow little car]}
  - {id: green_toy_car, name: green toy car, category: toy_car, color: green, size: medium, split: unseen_object, look: {color: green}, descriptions: [green toy car, green model car, green little car]}
  - {id: pink_donut, name: pink donut, category: donut, color: pink, size: medium, split: diverse, eval_seen: true, look: {frosting: pink}, descriptions: [pink donut, pink doughnut, pink frosted donut]}
  - {id: chocolate_donut, name: chocolate donut, category: donut, color: chocolate, size: medium, split: diverse, look: {frosting: brown}, descriptions: [chocolate donut, chocolate doughnut, chocolate frosted donut]}
  - {id: white_donut, name: white donut, category: donut, color: white, size: medium, split: diverse, look: {frosting: white}, descriptions: [white donut, white doughnut, white frosted donut]}
  - {id: pink_cupcake, name: pink cupcake, category: cupcake, color: pink, size: medium, split: diverse, eval_seen: true, look: {frosting: pink}, descriptions: [pink cupcake, pink muffin, pink frosted cupcake]}
  - {id: chocolate_cupcake, name: chocolate cupcake, category: cupcake, color: chocolate, size: medium, split: diverse, look: {frosting: brown, color: gold}, descriptions: [chocolate cupcake, chocolate muffin, chocolate frosted cupcake]}
  - {id: red_lego_brick, name: red lego brick, category: lego_brick, color: red, size: medium, split: diverse, eval_seen: true, look: {color: red}, descriptions: [red lego brick, red toy brick, red building brick]}
  - {id: yellow_lego_brick, name: yellow lego brick, category: lego_brick, color: yellow, size: medium, split: diverse, look: {color: yellow}, descriptions: [yellow lego brick, yellow toy brick, yellow building brick]}
  - {id: blue_lego_brick, name: blue lego brick, category: lego_brick, color: blue, size: medium, split: diverse, look: {color: blue}, descriptions: [blue lego brick, blue toy brick, blue building brick]}
  - {id: green_lego_brick, name: green lego brick, category: lego_brick, color: green, size: medium, split: unseen_object, look: {color: green}, descriptions: [green lego brick, green toy brick, green building brick]}
  - {id: blue_tissue_box, name: blue tissue box, category: tissue_box, color: blue, size: medium, split: diverse, eval_seen: true, look: {color: blue}, descriptions: [blue tissue box, blue box of tissues, blue kleenex box]}
  - {id: green_tissue_box, name: green tissue box, category: tissue_box, color: green, size: medium, split: diverse, look: {color: green}, descriptions: [green tissue box, green box of tissues, green kleenex box]}
  - {id: pink_tissue_box, name: pink tissue box, category: tissue_box, color: pink, size: medium, split: diverse, look: {color: pink}, descriptions: [pink tissue box, pink box of tissues, pink kleenex box]}
  - {id: brown_jar, name: brown jar, category: jar, color: brown, size: medium, split: diverse, eval_seen: true, look: {color: brown, lid: red}, descriptions: [brown jar, brown glass jar, brown jam jar]}
  - {id: red_jar, name: red jar, category: jar, color: red, size: medium, split: diverse, look: {color: dark_red, lid: gold}, descriptions: [red jar, red glass jar, red jam jar]}
  - {id: yellow_jar, name: yellow jar, category: jar, color: yellow, size: medium, split: diverse, look: {color: yellow, lid: white}, descriptions: [yellow jar, yellow glass jar, yellow jam jar]}
  - {id: purple_jar, name: purple jar, category: jar, color: purple, size: medium, split: unseen_object, look: {color: purple, lid: white}, descriptions: [purple jar, purple glass jar, purple jam jar]}
  - {id: brown_chocolate_bar, name: brown chocolate bar, category: chocolate_bar, color: brown, size: medium, split: diverse, eval_seen: true, look: {color: brown, stripe: red}, descriptions: [brown chocolate bar, brown candy bar, brown bar of chocolate]}
  - {id: red_chocolate_bar, name: red chocolate bar, category: chocolate_bar, color: red, size: medium, split: diverse, look: {color: red, stripe: white}, descriptions: [red chocolate bar, red candy bar, red bar of chocolate]}
  - {id: black_remote_control, name: black remote control, category: remote, color: black, size: medium, split: diverse, eval_seen: true, look: {color: black}, descriptions: [black remote control, black tv remote, black remote]}
  - {id: white_remote_control, name: white remote control, category: remote, color: white, size: medium, split: diverse, look: {color: white}, descriptions: [white remote control, white tv remote, white remote]}
  - {id: white_soap_bar, name: white soap bar, category: soap_bar, color: white, size: medium, split: diverse, eval_seen: true, look: {color: white}, descriptions: [white soap bar, white bar of soap, white soap]}
  - {id: pink_soap_bar, name: pink soap bar, category: soap_bar, color: pink, size: medium, split: diverse, look: {color: pink}, descriptions: [pink soap bar, pink bar of soap, pink soap]}
  - {id: green_soap_bar, name: green soap bar, category: soap_bar, color: green, size: medium, split: diverse, look: {color: lime}, descriptions: [green soap bar, green bar of soap, green soap]}
  - {id: white_baseball, name: white baseball, category: baseball, color: white, size: medium, split: diverse, look: {color: white}, descriptions: [white baseball, white base ball, white ball with red stitches]}
  - {id: gray_baseball, name: gray baseball, category: baseball, color: gray, size: medium, split: diverse, look: {color: silver}, descriptions: [gray baseball, gray base ball, gray ball with red stitches]}
  - {id: purple_eggplant, name: purple eggplant, category: eggplant, color: purple, size: medium, split: unseen_category, look: {color: purple}, descriptions: [purple eggplant, purple aubergine, purple vegetable with a green stem]}
  - {id: white_eggplant, name: white eggplant, category: eggplant, color: white, size: medium, split: unseen_category, look: {color: white}, descriptions: [white eggplant, white aubergine, white vegetable with a green stem]}
  - {id: black_eggplant, name: black eggplant, category: eggplant, color: black, size: medium, split: unseen_category, look: {color: black}, descriptions: [black eggplant, black aubergine, black vegetable with a green stem]}
  - {id: white_candle, name: white candle, category: candle, color: white, size: medium, split: unseen_category, look: {color: white}, descriptions: [white candle, white wax candle, white pillar candle]}
  - {id: red_candle, name: red candle, category: candle, color: red, size: medium, split: unseen_category, look: {color: red}, descriptions: [red candle, red wax candle, red pillar candle]}
  - {id: blue_candle, name: blue candle, category: candle, color: blue, size: medium, split: unseen_category, look: {color: blue}, descriptions: [blue candle, blue wax candle, blue pillar candle]}
  - {id: silver_thermos, name: silver thermos, category: thermos, color: silver, size: medium, split: unseen_category, look: {color: silver}, descriptions: [silver thermos, silver flask, silver travel bottle]}
  - {id: red_thermos, name: red thermos, category: thermos, color: red, size: medium, split: unseen_category, look: {color: red, cap: silver}, descriptions: [red thermos, red flask, red travel bottle]}
  - {id: green_thermos, name: green thermos, category: thermos, color: green, size: medium, split: unseen_category, look: {color: dark_green}, descriptions: [green thermos, green flask, green travel bottle]}
  - {id: red_strawberry, name: red strawberry, category: strawberry, color: red, size: medium, split: unseen_category, look: {color: red}, descriptions: [red strawberry, red berry, red berry with yellow seeds]}
  - {id: white_strawberry, name: white strawberry, category: strawberry, color: white, size: medium, split: unseen_category, look: {color: cream}, descriptions: [white strawberry, white berry, white berry with yellow seeds]}
  - {id: brown_teddy_bear, name: brown teddy bear, category: teddy_bear, color: brown, size: medium, split: unseen_category, look: {color: brown}, descriptions: [brown teddy bear, brown stuffed bear, brown plush toy]}
  - {id: white_teddy_bear, name: white teddy bear, category: teddy_bear, color: white, size: medium, split: unseen_category, look: {color: white, snout: pink}, descriptions: [white teddy bear, white stuffed bear, white plush toy]}
  - {id: pink_teddy_bear, name: pink teddy bear, category: teddy_bear, color: pink, size: medium, split: unseen_category, look: {color: pink, snout: white}, descriptions: [pink teddy bear, pink stuffed bear, pink plush toy]}
  - {id: red_bell_pepper, name: red bell pepper, category: bell_pepper, color: red, size: medium, split: unseen_category, look: {color: red}, descriptions: [red bell pepper, red pepper, red capsicum]}
  - {id: yellow_bell_pepper, name: yellow bell pepper, category: bell_pepper, color: yellow, size: medium, split: unseen_category, look: {color: yellow}, descriptions: [yellow bell pepper, yellow pepper, yellow capsicum]}
  - {id: green_bell_pepper, name: green bell pepper, category: bell_pepper, color: green, size: medium, split: unseen_category, look: {color: green, stem: dark_green}, descriptions: [green bell pepper, green pepper, green capsicum]}
  - {id: brown_basket, name: brown basket, category: basket, color: brown, size: medium, split: unseen_category, look: {color: tan, stripe: brown}, descriptions: [brown basket, brown wicker basket, brown woven basket]}
  - {id: white_basket, name: white basket, category: basket, color: white, size: medium, split: unseen_category, look: {color: white, stripe: tan}, descriptions: [white basket, white wicker basket, white woven basket]}
  - {id: green_avocado, name: green avocado, category: avocado, color: green, size: medium, split: unseen_category, look: {color: dark_green}, descriptions: [green avocado, green avocado fruit, green avocado with a brown stem]}
  - {id: black_avocado, name: black avocado, category: avocado, color: black, size: medium, split: unseen_category, look: {color: black}, descriptions: [black avocado, black avocado fruit, black avocado with a brown stem]}
  - {id: orange_peach, name: orange peach, category: peach, color: orange, size: medium, split: unseen_category, look: {color: orange, leaf: green}, descriptions: [orange peach, orange peach fruit, orange ripe peach]}
  - {id: pink_peach, name: pink peach, category: peach, color: pink, size: medium, split: unseen_category, look: {color: pink}, descriptions: [pink peach, pink peach fruit, pink ripe peach]}
  - {id: black_flashlight, name: black flashlight, category: flashlight, color: black, size: medium, split: unseen_category, look: {color: black}, descriptions: [black flashlight, black torch, black pocket flashlight]}
  - {id: yellow_flashlight, name: yellow flashlight, category: flashlight, color: yellow, size: medium, split: unseen_category, look: {color: yellow, end_color: black}, descriptions: [yellow flashlight, yellow torch, yellow pocket flashlight]}
  - {id: white_chess_pawn, name: white chess pawn, category: chess_piece, color: white, size: medium, split: open_world, look: {color: white}, descriptions: [white chess pawn, white pawn, white chess piece]}
  - {id: black_chess_pawn, name: black chess pawn, category: chess_piece, color: black, size: medium, split: open_world, look: {color: black}, descriptions: [black chess pawn, black pawn, black chess piece]}
  - {id: gold_trophy, name: gold trophy, category: trophy, color: gold, size: medium, split: open_world, look: {color: gold}, descriptions: [gold trophy, gold award cup, gold prize cup]}
  - {id: silver_trophy, name: silver trophy, category: trophy, color: silver, size: medium, split: open_world, look: {color: silver}, descriptions: [silver trophy, silver award cup, silver prize cup]}
  - {id: yellow_pineapple, name: yellow pineapple, category: pineapple, color: yellow, size: medium, split: open_world, look: {color: gold}, descriptions: [yellow pineapple, yellow tropical fruit, yellow pine apple]}
  - {id: green_pineapple, name: green pineapple, category: pineapple, color: green, size: medium, split: open_world, look: {color: lime}, descriptions: [green pineapple, green tropical fruit, green pine apple]}
