"""The view layer: figures from logs, the browser dashboard, the HTML run report and the
model's text report (docs/dashboard.md, docs/architecture.md "Modules"). matplotlib and
aiohttp are imported only when a figure or a server is made."""
