"""Phrasings of the breakfast tasks, written for this project the way untrained people describe them:
``ANNOTATIONS`` label scripted demonstrations, ``REQUESTS`` (held out) are typed by simulated users."""

ANNOTATIONS = {
    "pick-banana": [
        "put the banana in the basket", "pick up the banana and place it in the fruit basket",
        "grab the yellow banana and drop it into the purple basket", "move the banana into the basket",
        "take the banana and put it with the fruit", "banana goes in the basket", "lift the banana into the basket",
        "place the banana inside the purple basket", "pick the banana up and set it in the basket",
        "get the banana and put it in the bin with handles", "put the yellow fruit in the basket",
        "transfer the banana to the fruit basket", "grab banana, drop in basket",
        "pick up the banana and lay it in the basket", "can you put the banana into the basket"],
    "pick-fruit-basket": [
        "put the basket on the tray", "pick up the purple basket by its handle and set it on the black tray",
        "move the fruit basket onto the tray", "grab the basket handle and place it on the tray",
        "lift the basket and put it down on the black tray", "basket goes on the tray",
        "take the purple basket over to the tray", "place the fruit basket in the middle of the tray",
        "carry the basket to the tray", "pick the basket up by the green handle and put it on the tray",
        "set the purple basket onto the black tray", "move the basket with handles to the tray",
        "get the basket and drop it on the tray", "pick up the basket and place it on the tray",
        "could you put the fruit basket on the tray"],
    "pick-cereal": [
        "put the bowl on the tray", "pick up the green bowl and place it on the tray",
        "grab the cereal bowl by the edge and set it on the black tray", "move the bowl onto the tray",
        "take the green bowl over to the tray", "cereal bowl goes on the tray", "lift the bowl onto the tray",
        "place the cereal bowl on the black tray", "carry the green bowl to the tray",
        "grab the bowl rim and put the bowl on the tray", "set the bowl down on the tray",
        "transfer the cereal bowl to the tray", "get the bowl and put it on the tray",
        "pick up the bowl and put it on the black tray", "please move the green bowl to the tray"],
    "pour-cereal": [
        "pour the cup into the bowl", "pick up the blue cup and pour the marbles into the green bowl",
        "grab the cup of marbles and empty it into the cereal bowl", "pour the milk into the cereal bowl",
        "tip the blue cup over the bowl", "empty the cup into the bowl on the tray",
        "pour the balls from the cup into the bowl", "take the blue cup and pour it in the green bowl",
        "fill the cereal bowl from the blue cup", "pour the contents of the cup into the bowl",
        "lift the cup by its handle and pour into the bowl", "dump the marbles into the cereal bowl",
        "pour the blue cup out into the bowl", "pick up the cup and pour the marbles in the bowl",
        "can you pour the cup into the cereal bowl"],
    "pour-coffee": [
        "pour the cup into the coffee mug", "pick up the blue cup and pour the marbles into the yellow cup",
        "grab the cup of marbles and empty it into the coffee cup", "pour the milk into the coffee",
        "tip the blue cup over the yellow mug", "empty the cup into the coffee cup on the tray",
        "pour the balls from the blue cup into the mug", "take the blue cup and pour it in the yellow cup",
        "fill the coffee cup from the blue cup", "pour the contents of the blue cup into the coffee cup",
        "lift the cup by its handle and pour into the mug", "dump the marbles into the coffee mug",
        "pour the blue cup out into the yellow mug", "pick up the cup and pour the marbles in the coffee",
        "can you pour the cup into my coffee"],
}

REQUESTS = {
    "pick-banana": ["banana in the basket please", "yellow in purple", "put my banana with the fruit",
                    "the banana should go in the basket"],
    "pick-fruit-basket": ["bring the basket to the tray", "basket onto the black tray please",
                          "move the purple basket to the tray", "the basket should be on the tray"],
    "pick-cereal": ["bring my cereal bowl to the tray", "green bowl onto the tray please",
                    "move the bowl to the black tray", "the cereal bowl should be on the tray"],
    "pour-cereal": ["pour the marbles into my cereal", "milk in the cereal please",
                    "empty the blue cup into the green bowl", "fill up the cereal bowl"],
    "pour-coffee": ["pour the marbles into my coffee", "milk in the coffee please",
                    "empty the blue cup into the yellow mug", "fill up the coffee cup"],
}
