"""Shipping a trained actor: choosing and evaluating it (``ship``, ``python -m policies.shipping.ship``)
and rendering its model card (``model_card``)."""
