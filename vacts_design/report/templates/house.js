window.addEventListener("load", function () {
  var imgs = document.images, ok = 0;
  for (var i = 0; i < imgs.length; i++) {
    if (imgs[i].complete && imgs[i].naturalWidth > 0) { ok++; }
  }
  var fetched = performance.getEntriesByType("resource").filter(function (e) {
    return e.name.indexOf("data:") !== 0;
  });
  document.body.dataset.imagesOk = String(ok);
  document.body.dataset.imagesTotal = String(imgs.length);
  document.body.dataset.fetched = String(fetched.length);
  // how far the page is wider than the window (0: wide tables scroll in their own box)
  var root = document.documentElement;
  document.body.dataset.overflow = String(Math.max(0, root.scrollWidth - root.clientWidth));
  document.body.dataset.ready = "1";
});
